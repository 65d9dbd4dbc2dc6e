"""Layout of the robot-object-robot system around the object's centre.

The object (table) pose is (x, y, θ) in the world frame; θ is the heading of the *carrying
axis*, which points from robot 1 to robot 2. As in the paper (section 5), robot 1 walks
forward along the axis and robot 2 walks backward: robot 1 faces +θ, robot 2 faces θ + π,
and their CoMs sit L/2 behind and ahead of the centre.

This module owns that convention; every service imports it.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from common.arrays import Array
from common.geometry import wrap_angle

ROBOTS = (1, 2)


def arm_reach(L: float, hand_range: float) -> tuple[float, float]:
    """The CoM distances the arms can take, m: L ± both robots' hand range. Each robot's arm
    compliance keeps its hands within ±``hand_range`` (``arm.hand_range``, m) of their
    reference, and the table between them is rigid, so the torsos' distance can move by
    both ranges before either arm leaves its own."""
    return L - 2.0 * hand_range, L + 2.0 * hand_range


def axis_direction(theta: float) -> Array:
    """Unit vector of the carrying axis in the world frame."""
    return np.array([math.cos(theta), math.sin(theta)])


def robot_pose(
    center: tuple[float, float, float], L: float, robot: int
) -> tuple[float, float, float]:
    """Torso (CoM) pose (x, y, yaw) of ``robot`` for an object centre pose and CoM distance L, m."""
    x, y, theta = center
    sign = -1.0 if robot == 1 else 1.0
    d = axis_direction(theta)
    yaw = theta if robot == 1 else wrap_angle(theta + math.pi)
    return (float(x + sign * 0.5 * L * d[0]), float(y + sign * 0.5 * L * d[1]), yaw)


def center_pose(
    pose1: tuple[float, float, float], pose2: tuple[float, float, float]
) -> tuple[float, float, float]:
    """Object centre pose from both torso poses (inverse of :func:`robot_pose`)."""
    x = 0.5 * (pose1[0] + pose2[0])
    y = 0.5 * (pose1[1] + pose2[1])
    theta = math.atan2(pose2[1] - pose1[1], pose2[0] - pose1[0])
    return (x, y, theta)


def to_axis_frame(point: npt.ArrayLike, theta: float) -> Array:
    """World xy → (along the carrying axis, lateral) components, same origin."""
    p = np.asarray(point, dtype=float)
    c, s = math.cos(theta), math.sin(theta)
    return np.array([c * p[..., 0] + s * p[..., 1], -s * p[..., 0] + c * p[..., 1]]).T


def from_axis_frame(point: npt.ArrayLike, theta: float) -> Array:
    """(along, lateral) components → world xy, same origin."""
    p = np.asarray(point, dtype=float)
    c, s = math.cos(theta), math.sin(theta)
    return np.array([c * p[..., 0] - s * p[..., 1], s * p[..., 0] + c * p[..., 1]]).T
