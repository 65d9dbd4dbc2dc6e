"""The run's coordinate frames, after REP-103 and REP-105, for the Foxglove and ROS 2 channels.

- ``map``: the world frame of docs/architecture.md ("Frames and units"): x, y on the floor
  from the map's corner, z up, m. Fixed.
- ``robot_{i}/odom``: robot i's odometry frame. Its pose in ``map`` is what the robot does
  not know: its odometry's drift and its slips. Continuous, drifting.
- ``robot_{i}/base_link``: robot i's torso, at its CoM, x forward, y left, z up (the
  agents' torso frame). Its pose in ``robot_{i}/odom`` is the robot's own estimate
  (``RobotState.com``: x, y, yaw); its pose in ``map`` (through the odom frame) is the
  truth (``Truth.robots[i].com``, ``yaw``).
- ``table``: the table's centre on the floor, x along the carrying axis (robot 1 → robot 2).

:func:`transforms` turns a ``Truth`` and the robots' latest estimates into those transforms,
so ``map → odom → base_link`` composes to the true torso pose, and ``map → odom`` is the
estimate's error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from common import messages as m

MAP = "map"
TABLE = "table"
TABLE_HEIGHT = 0.25
"""Height of the table top drawn in the scene, m (the rerun scene's)."""


def odom(robot: int) -> str:
    return f"robot_{robot}/odom"


def base_link(robot: int) -> str:
    return f"robot_{robot}/base_link"


@dataclass(frozen=True)
class Transform:
    """Pose of ``child`` in ``parent``: translation (m) and a rotation about z (rad)."""

    parent: str
    child: str
    x: float
    y: float
    z: float
    yaw: float

    def quaternion(self) -> tuple[float, float, float, float]:
        """The rotation as (x, y, z, w)."""
        return (0.0, 0.0, math.sin(self.yaw / 2), math.cos(self.yaw / 2))


def pose_in_odom(truth: m.RobotTruth, estimate: m.RobotState | None) -> tuple[float, float, float]:
    """x, y (m), yaw (rad) of base_link in the odom frame: the estimate, else the truth."""
    if estimate is None:
        return truth.com[0], truth.com[1], truth.yaw
    return estimate.com[0], estimate.com[1], estimate.com[2]


def transforms(truth: m.Truth, estimates: dict[int, m.RobotState]) -> list[Transform]:
    """``map → robot_i/odom``, ``robot_i/odom → robot_i/base_link`` and ``map → table``.

    ``estimates``: each robot's latest state (missing: odom coincides with map's pose of the
    truth, i.e. no error known yet).
    """
    out: list[Transform] = []
    for i, robot in enumerate(truth.robots, start=1):
        ex, ey, eyaw = pose_in_odom(robot, estimates.get(i))
        tx, ty, tz = robot.com
        yaw = robot.yaw - eyaw
        c, s = math.cos(yaw), math.sin(yaw)
        # map→odom ∘ odom→base_link = map→base_link (the truth): t = R(yaw) e + t_mo
        out.append(
            Transform(MAP, odom(i), tx - (c * ex - s * ey), ty - (s * ex + c * ey), 0.0, yaw)
        )
        out.append(Transform(odom(i), base_link(i), ex, ey, tz, eyaw))
    x, y, yaw = truth.table
    out.append(Transform(MAP, TABLE, x, y, 0.0, yaw))
    return out
