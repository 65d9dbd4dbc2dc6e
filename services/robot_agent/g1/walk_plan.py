"""A walk: footholds, swing trajectories and the ZMP reference, in the world frame.

The feet are named by their ankle-roll frame: a foothold is that frame's x, y (m, world) on
the floor; the sole's centre, where the ZMP reference sits in single support, is
``SOLE_OFFSET`` ahead of it along the foot's yaw. Each foothold is ``(step_length,
step_lateral)`` beyond the standing foot's along that foot's yaw and turned ``turn_step``
from it (the start's heading is 0): straight walks in any direction, or turns in place.
Footholds are re-anchored as they land (:meth:`WalkPlan.shift`). Times in s from the start
of the walk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from common.arrays import Array
from common.config import G1WalkConfig

SIDES = ("left", "right")

SOLE_OFFSET = np.array([0.035, 0.0])
"""Sole centre ahead of the ankle-roll frame, m (common.g1.mujoco_model.FOOT_CENTRE)."""


def _rotation(yaw: float) -> Array:
    """The 2-D rotation by ``yaw`` (rad)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def _other(side: str) -> str:
    return "right" if side == "left" else "left"


@dataclass(frozen=True)
class Swing:
    """One step: foot ``side`` leaves ``start`` at ``t_lift`` and lands on ``end`` at
    ``t_land`` (x, y, m, world; s)."""

    side: str
    t_lift: float
    t_land: float
    start: Array
    end: Array
    yaw_start: float = 0.0
    """The foot's yaw at the lift, rad (world, about +z)."""
    yaw_end: float = 0.0
    """The foot's yaw at the landing, rad."""


@dataclass(frozen=True)
class FeetReference:
    """Where the feet are to be at one instant."""

    xy: dict[str, Array]
    """Ankle-roll frame x, y per side, m, world."""
    lift: dict[str, float]
    """Height above its floor pose per side, m."""
    yaw: dict[str, float]
    """Yaw per side, rad (world, about +z)."""
    stance: frozenset[str]
    """The feet on the floor."""


class WalkPlan:
    """Footholds and timings of a straight walk from the feet at ``feet`` (ankle x, y).

    Args:
        cfg: the walk's parameters.
        feet: ankle-roll frame x, y per side at the start, m, world.
    """

    def __init__(self, cfg: G1WalkConfig, feet: dict[str, Array]) -> None:
        self.cfg = cfg
        self.start_feet = {s: np.array(feet[s], dtype=float) for s in SIDES}
        pos = {s: self.start_feet[s].copy() for s in SIDES}
        yaw = dict.fromkeys(SIDES, 0.0)
        step = np.array([cfg.step_length, cfg.step_lateral])
        swings: list[Swing] = []
        t = cfg.start_s
        leads_left = cfg.step_lateral > 0.0 or cfg.turn_step > 0.0
        side = "left" if leads_left else "right"
        for i in range(cfg.steps):
            share = 0.5 if i == 0 else 1.0
            if i == cfg.steps - 1:
                share = 0.0  # the last step brings the feet together
            heading = yaw[_other(side)] + share * cfg.turn_step
            offset = self.start_feet[side] - self.start_feet[_other(side)] + share * step
            end = pos[_other(side)] + _rotation(heading) @ offset
            if i == cfg.steps - 1:
                heading = yaw[_other(side)]
            swings.append(
                Swing(side, t, t + cfg.single_support_s, pos[side].copy(), end, yaw[side], heading)
            )
            pos[side], yaw[side] = end, heading
            t += cfg.single_support_s + cfg.double_support_s
            side = _other(side)
        self.swings = swings
        self.end_time = t + cfg.end_s
        """When the walk is over (standing still), s."""

    def shift(self, first: int, offset: Array) -> None:
        """Move the plan from swing ``first`` on by ``offset`` (x, y, m): that swing's and the
        later ones' footholds, and the foot that stands meanwhile (its last foothold)."""
        side = self.swings[first].side
        for i in range(first, len(self.swings)):
            sw = self.swings[i]
            self.swings[i] = replace(sw, start=sw.start + offset, end=sw.end + offset)
        before = [i for i in range(first) if self.swings[i].side != side]
        if before:
            sw = self.swings[before[-1]]
            self.swings[before[-1]] = replace(sw, end=sw.end + offset)
        else:
            self.start_feet[_other(side)] = self.start_feet[_other(side)] + offset

    def feet_at(self, t: float) -> FeetReference:
        """The feet reference at time ``t`` (s): a swing foot moves on a quintic in x, y and
        a sin² arch of ``swing_height``."""
        xy = {s: self.start_feet[s].copy() for s in SIDES}
        lift = dict.fromkeys(SIDES, 0.0)
        yaw = dict.fromkeys(SIDES, 0.0)
        stance = set(SIDES)
        for sw in self.swings:
            if t >= sw.t_land:
                xy[sw.side] = sw.end.copy()
                yaw[sw.side] = sw.yaw_end
            elif t >= sw.t_lift:
                u = (t - sw.t_lift) / (sw.t_land - sw.t_lift)
                smooth = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
                xy[sw.side] = sw.start + (sw.end - sw.start) * smooth
                yaw[sw.side] = sw.yaw_start + (sw.yaw_end - sw.yaw_start) * smooth
                lift[sw.side] = self.cfg.swing_height * math.sin(math.pi * u) ** 2
                stance.discard(sw.side)
            else:
                break
        return FeetReference(xy=xy, lift=lift, yaw=yaw, stance=frozenset(stance))

    def zmp_at(self, t: float) -> Array:
        """The ZMP reference at ``t`` (x, y, m, world): on the stance sole's centre in single
        support; in double support on the sole that has just landed, or (``zmp_ramp``)
        moving linearly from the other one to it (over the last
        0.8 s of the start, from between the feet to the first stance foot; over 0.4 s after
        the last step, back between the feet)."""
        feet = self.feet_at(t)
        sole = {s: feet.xy[s] + _rotation(feet.yaw[s]) @ SOLE_OFFSET for s in SIDES}
        if len(feet.stance) == 1:
            return sole[next(iter(feet.stance))]
        middle = 0.5 * (sole["left"] + sole["right"])
        upcoming = next((sw for sw in self.swings if sw.t_lift > t), None)
        done = [sw for sw in self.swings if sw.t_land <= t]
        if not done:
            if upcoming is None:
                return middle
            u = min(1.0, max(0.0, (t - (self.cfg.start_s - 0.8)) / 0.8))
            return middle + (sole[_other(upcoming.side)] - middle) * (u * u * (3.0 - 2.0 * u))
        last = done[-1]
        if upcoming is None:
            u = min(1.0, (t - last.t_land) / 0.4)
            return sole[last.side] + (middle - sole[last.side]) * u
        if not self.cfg.zmp_ramp:  # on the foot that has just landed, all double support
            return sole[last.side]
        # from the foot that stood through the last swing to the one that has just landed
        ds = self.cfg.double_support_s
        u = min(1.0, max(0.0, (t - (upcoming.t_lift - ds)) / ds))
        return sole[_other(last.side)] + (sole[last.side] - sole[_other(last.side)]) * u
