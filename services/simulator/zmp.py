"""Measured ZMP and support polygon: plain geometry, no MuJoCo.

The ZMP is computed like the paper's appendix A (eq. A.2-A.7): the body carried by the legs
(here the torso, mass M_c, CoM X_c) is subject to gravity, its inertial force and the
external wrench of the arms measured at the shoulders; the ZMP is the point of the floor
where the moment of the (opposite) ground reaction has no horizontal component.
With F^ext the sum of the external forces and τ^ext their moment about the CoM:

    f° = M_c g − M_c Ẍ_c + F^ext                          (A.4)
    τ° = X_c × f° + τ^ext                                  (A.6)
    p  = N (n × τ°) / (f° · n)                             (A.2)

which reduces to eq. A.7 / eq. 2 when written out.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def measured_zmp(
    mass: float,
    com: FloatArray,
    com_acc: FloatArray,
    f_ext: FloatArray,
    tau_ext: FloatArray,
    g: float,
) -> tuple[FloatArray, float]:
    """ZMP on the floor z = 0 (eq. A.2-A.7), world frame.

    Args:
        mass: M_c, kg (the body carried by the legs).
        com: X_c, its CoM, m, world.
        com_acc: Ẍ_c, m/s², world (without gravity).
        f_ext: F^ext, sum of external forces on the body, N, world.
        tau_ext: τ^ext, their moment about X_c, N·m, world.
        g: gravity magnitude, m/s².

    Returns:
        (p, f_n): the ZMP (x, y) in m, and f_n° = f°·n in N (negative while standing).
    """
    f_o = mass * np.array([0.0, 0.0, -g]) - mass * np.asarray(com_acc) + np.asarray(f_ext)
    tau_o = np.cross(np.asarray(com), f_o) + np.asarray(tau_ext)
    f_n = float(f_o[2])
    # n × τ° = (−τ_y, τ_x, 0)
    p = np.array([-tau_o[1], tau_o[0]]) / f_n
    return p, f_n


def convex_hull(points: FloatArray) -> FloatArray:
    """Convex hull of 2D points, counter-clockwise, no repeated vertex (monotone chain)."""
    pts = sorted({(float(x), float(y)) for x, y in np.asarray(points)})
    if len(pts) <= 2:
        return np.array(pts, dtype=float).reshape(-1, 2)

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], dtype=float)


def inside_polygon(point: FloatArray, hull: FloatArray, margin: float = 0.0) -> bool:
    """Whether ``point`` is inside the counter-clockwise convex ``hull`` (edges count inside)."""
    if len(hull) < 3:
        return False
    p = np.asarray(point, dtype=float)
    for i in range(len(hull)):
        a, b = hull[i], hull[(i + 1) % len(hull)]
        edge = b - a
        if edge[0] * (p[1] - a[1]) - edge[1] * (p[0] - a[0]) < -margin * np.hypot(*edge):
            return False
    return True


def foot_corners(x: float, y: float, yaw: float, length: float, width: float) -> FloatArray:
    """The 4 sole corners of a foot centred at (x, y) with heading yaw, m, world."""
    c, s = np.cos(yaw), np.sin(yaw)
    local = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float) * [
        0.5 * length,
        0.5 * width,
    ]
    return np.column_stack(
        [x + c * local[:, 0] - s * local[:, 1], y + s * local[:, 0] + c * local[:, 1]]
    )


def split_normal_force(
    f_total: float, zmp: FloatArray, feet_xy: list[FloatArray]
) -> list[float]:
    """Share the total normal force between feet in contact by the lever rule on the ZMP, N.

    The ZMP is projected on the segment between the two foot centres; a single foot takes all.
    """
    if len(feet_xy) == 0:
        return []
    if len(feet_xy) == 1:
        return [f_total]
    a, b = np.asarray(feet_xy[0]), np.asarray(feet_xy[1])
    d = b - a
    t = float(np.clip(np.dot(np.asarray(zmp) - a, d) / max(float(np.dot(d, d)), 1e-12), 0, 1))
    return [f_total * (1.0 - t), f_total * t]
