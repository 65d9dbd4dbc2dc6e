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

Everything here works on plain Python floats (tuples of 2 or 3): for vectors this small they
are several times faster than numpy, and the simulator calls these functions every tick.
Inputs may be any sequence of numbers (lists, tuples, numpy arrays).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

Vec2 = tuple[float, float]
"""x, y, m."""
Vec3 = tuple[float, float, float]
"""x, y, z."""


def cross(a: Sequence[float], b: Sequence[float]) -> Vec3:
    """a × b for 3-vectors (same operation order as numpy.cross)."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def measured_zmp(
    mass: float,
    com: Sequence[float],
    com_acc: Sequence[float],
    f_ext: Sequence[float],
    tau_ext: Sequence[float],
    g: float,
) -> tuple[Vec2, float]:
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
    f_o = (
        f_ext[0] - mass * com_acc[0],
        f_ext[1] - mass * com_acc[1],
        mass * -g - mass * com_acc[2] + f_ext[2],
    )
    c = cross(com, f_o)
    tau_x, tau_y = c[0] + tau_ext[0], c[1] + tau_ext[1]
    f_n = float(f_o[2])
    # n × τ° = (−τ_y, τ_x, 0)
    return (float(-tau_y / f_n), float(tau_x / f_n)), f_n


def _turn(o: Vec2, a: Vec2, b: Vec2) -> float:
    """z of (a − o) × (b − o): > 0 if o → a → b turns counter-clockwise."""
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def convex_hull(points: Sequence[Sequence[float]]) -> list[Vec2]:
    """Convex hull of 2D points, counter-clockwise, no repeated vertex (monotone chain)."""
    pts = sorted({(float(p[0]), float(p[1])) for p in points})
    if len(pts) <= 2:
        return pts
    lower: list[Vec2] = []
    for p in pts:
        while len(lower) >= 2 and _turn(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[Vec2] = []
    for p in reversed(pts):
        while len(upper) >= 2 and _turn(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def inside_polygon(
    point: Sequence[float], hull: Sequence[Sequence[float]], margin: float = 0.0
) -> bool:
    """Whether ``point`` is inside the counter-clockwise convex ``hull`` (edges count inside).

    ``margin`` (m) shrinks the polygon: the point must be at least that far inside each edge.
    """
    n = len(hull)
    if n < 3:
        return False
    px, py = float(point[0]), float(point[1])
    for i in range(n):
        ax, ay = hull[i][0], hull[i][1]
        bx, by = hull[(i + 1) % n][0], hull[(i + 1) % n][1]
        ex, ey = bx - ax, by - ay
        if ex * (py - ay) - ey * (px - ax) < -margin * math.hypot(ex, ey):
            return False
    return True


def split_normal_force(
    f_total: float, zmp: Sequence[float], feet_xy: Sequence[Sequence[float]]
) -> list[float]:
    """Share the total normal force between feet in contact by the lever rule on the ZMP, N.

    The ZMP is projected on the segment between the two foot centres; a single foot takes all.
    """
    if len(feet_xy) == 0:
        return []
    if len(feet_xy) == 1:
        return [f_total]
    ax, ay = feet_xy[0][0], feet_xy[0][1]
    dx, dy = feet_xy[1][0] - ax, feet_xy[1][1] - ay
    t = ((zmp[0] - ax) * dx + (zmp[1] - ay) * dy) / max(dx * dx + dy * dy, 1e-12)
    t = min(max(float(t), 0.0), 1.0)
    return [f_total * (1.0 - t), f_total * t]


def _segment_distance(p: Vec2, a: Sequence[float], b: Sequence[float]) -> float:
    """Euclidean distance from ``p`` to the segment a-b, m."""
    ex, ey = b[0] - a[0], b[1] - a[1]
    length2 = ex * ex + ey * ey
    t = 0.0 if length2 <= 0.0 else ((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / length2
    t = min(max(t, 0.0), 1.0)
    return math.hypot(p[0] - a[0] - t * ex, p[1] - a[1] - t * ey)


def polygon_margin(point: Sequence[float], hull: Sequence[Sequence[float]]) -> float:
    """Signed distance from ``point`` to the edge of the counter-clockwise convex ``hull``, m:
    positive inside (the distance to the nearest edge), negative outside (minus the distance
    to the polygon), −inf for an empty hull. A hull of one or two points (no area) counts as
    outside everywhere: the margin is minus the distance to that point or segment."""
    n = len(hull)
    if n == 0:
        return -math.inf
    p = (float(point[0]), float(point[1]))
    if n < 3:
        return -_segment_distance(p, hull[0], hull[-1])
    if inside_polygon(p, hull):
        inside = math.inf
        for i in range(n):
            ax, ay = hull[i][0], hull[i][1]
            bx, by = hull[(i + 1) % n][0], hull[(i + 1) % n][1]
            ex, ey = bx - ax, by - ay
            inside = min(inside, (ex * (p[1] - ay) - ey * (p[0] - ax)) / math.hypot(ex, ey))
        return inside
    return -min(_segment_distance(p, hull[i], hull[(i + 1) % n]) for i in range(n))
