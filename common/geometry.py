"""Plane geometry shared by the planner, the MPC, the agents and the simulator.

Angles in rad, lengths in m, points (x, y) in the frame they are given in.
"""

from __future__ import annotations

import math

Vec2 = tuple[float, float]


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
