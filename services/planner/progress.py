"""When a goal is reached, and how far the pair is from it until then: the planner's answer to
a goal (``planner/goal_status``).

:class:`GoalProgress` follows one goal at a time. Fed the object's estimated centre (both
agents' estimates combined, :func:`common.pair.center_pose`: x, y in m, yaw in rad, world
frame) and whether both agents stand, it says when a status is due: at once for a new goal,
every :data:`PROGRESS_EVERY_S` of sim time while the pair walks, and once with ``reached``
when the centre has stayed within the planner's goal tolerance, both agents standing, for
:data:`REACHED_HOLD_S` of sim time. After that, nothing until the next goal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from common.geometry import wrap_angle

PROGRESS_EVERY_S = 1.0
"""Sim seconds between two statuses while the pair walks to the goal."""
REACHED_HOLD_S = 1.0
"""Sim seconds the pair stands within the tolerance before the goal counts as reached."""

Pose = tuple[float, float, float]
"""x, y (m), yaw (rad), world frame."""


@dataclass(frozen=True)
class Progress:
    """One status of the goal followed."""

    goal: Pose
    distance_m: float
    """Of the estimated centre to the goal, m."""
    heading_error_rad: float
    """|heading error|, rad."""
    reached: bool


def goal_error(centre: Pose, goal: Pose) -> tuple[float, float]:
    """Distance (m) and |heading error| (rad) of ``centre`` to ``goal``."""
    return (
        math.hypot(centre[0] - goal[0], centre[1] - goal[1]),
        abs(wrap_angle(centre[2] - goal[2])),
    )


class GoalProgress:
    """The reached rule and the status cadence for the goal the planner last planned."""

    def __init__(self, tol_xy: float, tol_yaw: float) -> None:
        self.tol_xy = tol_xy
        """Goal tolerance on the distance, m (``planner.goal_tolerance_xy``)."""
        self.tol_yaw = tol_yaw
        """Goal tolerance on the heading, rad (``planner.goal_tolerance_yaw``)."""
        self.goal: Pose | None = None
        """The goal followed; None before the first and once it is reached."""
        self._last_sent: float | None = None
        self._inside_since: float | None = None

    def start(self, goal: Pose, centre: Pose, stamp: float) -> Progress:
        """Follow ``goal`` from sim time ``stamp`` (s; a new goal replaces the last): its first
        status, due at once."""
        self.goal = goal
        self._last_sent, self._inside_since = stamp, None
        return self._progress(centre, reached=False)

    def update(self, stamp: float, centre: Pose, standing: bool) -> Progress | None:
        """The status due at sim time ``stamp`` (s), if any."""
        if self.goal is None:
            return None
        if self._last_sent is not None and stamp < self._last_sent:  # the clock went back
            self._last_sent, self._inside_since = None, None
        distance, heading = goal_error(centre, self.goal)
        if distance <= self.tol_xy and heading <= self.tol_yaw and standing:
            if self._inside_since is None:
                self._inside_since = stamp
            if stamp - self._inside_since >= REACHED_HOLD_S:
                progress = self._progress(centre, reached=True)
                self.goal = None
                return progress
        else:
            self._inside_since = None
        if self._last_sent is None or stamp - self._last_sent >= PROGRESS_EVERY_S:
            self._last_sent = stamp
            return self._progress(centre, reached=False)
        return None

    def _progress(self, centre: Pose, reached: bool) -> Progress:
        assert self.goal is not None
        distance, heading = goal_error(centre, self.goal)
        return Progress(self.goal, distance, heading, reached)
