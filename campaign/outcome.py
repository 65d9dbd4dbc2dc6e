"""A trial's outcome, scored from the truth over the run, and its failure classes.

Success (the closed-loop acceptance of tests/test_closed_loop.py): the table ends within
``planner.goal_tolerance_xy`` / ``_yaw`` of the goal, the measured ZMP is in its support
polygon on ≥ 99 % of ticks for each robot, nothing collides, the CoM distance never leaves
the arms' reach (:func:`common.pair.arm_reach`: L ± both robots' ``arm.hand_range``), the
FSM of both robots ends in state 1, and nothing raised.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from common import config as cfg
from common.geometry import wrap_angle
from common.loop import TickRecord
from common.pair import arm_reach
from services.simulator.zmp import polygon_margin

ZMP_SHARE_MIN = 0.99
"""Share of ticks with the measured ZMP in support each robot needs (issue 7)."""

FAILURE_CLASSES = (
    "goal_missed",
    "zmp_out_of_support",
    "collision",
    "arm_range_exceeded",
    "fsm_stuck",
    "exception",
)
"""Every failure class, in the order the summary picks a trial's first class."""


@dataclass
class Outcome:
    """What the truth says about one run (an ``exception`` run: what it said until then)."""

    goal_error_m: float = math.nan
    """Table centre to goal, m, at the end."""
    goal_error_rad: float = math.nan
    """Table heading to goal heading, |rad|, at the end."""
    zmp_in_support: tuple[float, float] = (math.nan, math.nan)
    """Share of ticks with the measured ZMP in the support polygon, per robot."""
    zmp_margin_min: tuple[float, float] = (math.nan, math.nan)
    """Smallest signed distance ZMP → support polygon edge over the run, m (< 0: outside)."""
    collision_ticks: int = 0
    distance_error_max: float = math.nan
    """max |CoM distance − model.L| over the run, m."""
    fsm_states: tuple[int, ...] = ()
    """FSM states seen on any robot."""
    fsm_final: tuple[int, int] = (0, 0)
    """Each robot's FSM state on the last tick it stepped (0: never stepped)."""
    fsm_ticks_outside_1: int = 0
    """Robot-ticks spent in a state other than 1."""
    ticks: int = 0
    exception: str = ""
    margin_series: list[float] = field(default_factory=list, repr=False)
    """Per tick, the smaller ZMP margin of the two robots, m (kept for the worst trials)."""


def score(scenario: cfg.Scenario, records: list[TickRecord], exception: str = "") -> Outcome:
    """Score a run (``records`` from tick 0) against the scenario's goal and limits."""
    out = Outcome(exception=exception, ticks=len(records))
    if not records:
        return out
    goal = scenario.world.goal
    assert goal is not None
    table = records[-1].truth.table
    out.goal_error_m = math.hypot(table[0] - goal.x, table[1] - goal.y)
    out.goal_error_rad = abs(wrap_angle(table[2] - goal.yaw))
    inside = [0, 0]
    margin_min = [math.inf, math.inf]
    distance_max = 0.0
    states: set[int] = set()
    final = [0, 0]
    for rec in records:
        robots = rec.truth.robots
        tick_margin = math.inf
        for i, r in enumerate(robots):
            inside[i] += r.zmp_in_support
            margin = polygon_margin(r.zmp, r.support_polygon)
            margin_min[i] = min(margin_min[i], margin)
            tick_margin = min(tick_margin, margin)
        out.margin_series.append(tick_margin)
        out.collision_ticks += rec.truth.collision
        c1, c2 = robots[0].com, robots[1].com
        distance = math.hypot(c2[0] - c1[0], c2[1] - c1[1])
        distance_max = max(distance_max, abs(distance - scenario.model.L))
        for robot, state in rec.states.items():
            states.add(state.fsm_state)
            final[robot - 1] = state.fsm_state
            out.fsm_ticks_outside_1 += state.fsm_state != 1
    n = len(records)
    out.zmp_in_support = (inside[0] / n, inside[1] / n)
    out.zmp_margin_min = (margin_min[0], margin_min[1])
    out.distance_error_max = distance_max
    out.fsm_states = tuple(sorted(states))
    out.fsm_final = (final[0], final[1])
    return out


def failures(scenario: cfg.Scenario, out: Outcome) -> list[str]:
    """The failure classes of an outcome, in :data:`FAILURE_CLASSES` order (empty: success).

    A run that raised is only ``exception``: it did not run to its end, so the rest of its
    criteria were not measured (its metrics say what the truth said until then)."""
    if out.exception:
        return ["exception"]
    pc = scenario.planner
    found = []
    xy_ok = out.goal_error_m <= pc.goal_tolerance_xy
    if not (xy_ok and out.goal_error_rad <= pc.goal_tolerance_yaw):
        found.append("goal_missed")
    if not all(share >= ZMP_SHARE_MIN for share in out.zmp_in_support):
        found.append("zmp_out_of_support")
    if out.collision_ticks > 0:
        found.append("collision")
    reach = arm_reach(scenario.model.L, scenario.arm.hand_range)[1] - scenario.model.L
    if not out.distance_error_max <= reach:
        found.append("arm_range_exceeded")
    if out.fsm_final != (1, 1):
        found.append("fsm_stuck")
    return found
