"""Plane geometry shared by the planner, the MPC, the agents and the simulator.

Angles in rad, lengths in m, points (x, y) in the frame they are given in.
"""

from __future__ import annotations

import math

import numpy as np

from common.arrays import Array

Vec2 = tuple[float, float]
Pose2 = tuple[float, float, float]
"""A planar pose (x, y, yaw): m, m, rad."""


def wrap_angle(angle: float) -> float:
    """Angle in [-π, π), rad."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def foot_corners(x: float, y: float, yaw: float, length: float, width: float) -> list[Vec2]:
    """The four corners of a foot sole: a ``length`` × ``width`` rectangle (m) centred on
    (x, y), its length along ``yaw`` (rad).

    Order: front-left, back-left, back-right, front-right (in the foot frame).
    """
    c, s = math.cos(yaw), math.sin(yaw)
    hl, hw = 0.5 * length, 0.5 * width
    return [
        (x + c * lx - s * ly, y + s * lx + c * ly)
        for lx, ly in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))
    ]


def se2(x: float, y: float, yaw: float) -> Array:
    """Planar homogeneous transform (3×3) of the pose (x, y, yaw)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def se2_params(T: Array) -> Pose2:
    """(x, y, yaw) of a planar transform."""
    return float(T[0, 2]), float(T[1, 2]), math.atan2(T[1, 0], T[0, 0])


def se2_inv(T: Array) -> Array:
    """Inverse of a planar transform."""
    R, t = T[:2, :2], T[:2, 2]
    out = np.eye(3)
    out[:2, :2] = R.T
    out[:2, 2] = -R.T @ t
    return out


def relative_pose(object_in_self: Pose2, object_in_partner: Pose2) -> Pose2:
    """T_{partner}^{self} = T_ob^{self} (T_ob^{partner})⁻¹ (eq. 22): the partner's torso pose
    in this torso's frame, from the object's pose in each torso frame (eq. 21)."""
    return se2_params(se2(*object_in_self) @ se2_inv(se2(*object_in_partner)))


def torso_offset_in_object_frame(object_in_1: Pose2, object_in_2: Pose2) -> Vec2:
    """Robot 2's torso minus robot 1's, in the object's frame (x along the carrying axis,
    robot 1 → robot 2; y lateral), m, from the object's pose in each torso frame (eq. 21).

    Closed-loop kinematics through the object (eqs. 21-22): neither odometry nor a slip of
    either robot enters it, so it measures how far apart the torsos really are.
    """
    p1 = se2_inv(se2(*object_in_1))[:2, 2]
    p2 = se2_inv(se2(*object_in_2))[:2, 2]
    d = p2 - p1
    return float(d[0]), float(d[1])
