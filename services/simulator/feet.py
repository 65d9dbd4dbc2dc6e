"""Kinematic feet: where each foot is at a sim time, from the footsteps being executed.

A footstep (common.messages.Footstep) is a support interval [t_start, t_end) of one foot at
(x, y, yaw), half-open (:func:`common.footsteps.in_support`): the foot lifts at t_end.
Between two support intervals of the same foot the foot swings: its pose is interpolated
(smoothstep) and lifted by ``swing_height`` · sin(π s). Before the first step and after the
last one the foot stays where it is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from common.footsteps import has_landed, has_lifted, in_support
from common.geometry import wrap_angle
from common.messages import Footstep


@dataclass(frozen=True)
class FootPose:
    """Foot sole centre x, y, z (m, world), yaw (rad), and whether it bears weight."""

    x: float
    y: float
    z: float
    yaw: float
    contact: bool


def foot_pose(steps: list[Footstep], t: float, rest: FootPose, swing_height: float) -> FootPose:
    """Pose of one foot at time ``t`` (s) from its own footsteps, sorted by t_start.

    ``rest`` is where the foot is if no step covers or precedes ``t``.
    """
    prev: Footstep | None = None
    for step in steps:
        if in_support(step, t):
            return FootPose(step.x, step.y, 0.0, step.yaw, True)
        if not has_landed(step, t):
            start = (prev.x, prev.y, prev.yaw, prev.t_end) if prev is not None else None
            if start is None:
                return rest
            x0, y0, yaw0, t0 = start
            duration = step.t_start - t0
            s = 1.0 if duration <= 0.0 else min(max((t - t0) / duration, 0.0), 1.0)
            w = s * s * (3.0 - 2.0 * s)  # smoothstep: zero speed at lift-off and touch-down
            return FootPose(
                x0 + w * (step.x - x0),
                y0 + w * (step.y - y0),
                swing_height * math.sin(math.pi * s),
                wrap_angle(yaw0 + w * wrap_angle(step.yaw - yaw0)),
                False,
            )
        prev = step
    if prev is not None:
        return FootPose(prev.x, prev.y, 0.0, prev.yaw, True)
    return rest


def split_by_side(steps: list[Footstep]) -> dict[str, list[Footstep]]:
    """Footsteps of each foot, sorted by start time."""
    out: dict[str, list[Footstep]] = {"left": [], "right": []}
    for s in steps:
        out[s.side].append(s)
    for v in out.values():
        v.sort(key=lambda s: s.t_start)
    return out


def steps_begun(steps: list[Footstep], t: float) -> list[Footstep]:
    """One foot's footsteps (sorted by t_start) begun by time ``t`` (s): supports under way or
    past, and a swing in the air (the foot lands). A robot whose agent is gone takes no other
    step."""
    begun: list[Footstep] = []
    for step in steps:
        lifted = bool(begun) and has_lifted(begun[-1], t)  # the swing to this step has begun
        if not has_landed(step, t) and not lifted:
            break
        begun.append(step)
    return begun
