"""Exact 2-D geometry, independent of the occupancy grid: clearance of rectangles to obstacles.

Used to re-check planner output (tests, and a service may use it as a final guard):
convex polygon ↔ box distance by separating axes and vertex-edge distances, polygon ↔
cylinder by centre-to-polygon distance, polygon ↔ map border by vertex coordinates.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from common.arrays import Array
from common.config import Box, Cylinder, WorldConfig
from common.world_map import Rect, place_rects, rect_corners

Polygon = Array
"""A convex polygon: its K vertices (K, 2) in order around it, m."""


def _point_segment_distance(p: Array, a: Array, b: Array) -> Array:
    """Distances of points p (N, 2) to the segment a-b, m."""
    ab = b - a
    t = np.clip(((p - a) @ ab) / max(float(ab @ ab), 1e-18), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def _convex_overlap(p: Polygon, q: Polygon) -> bool:
    """Two convex polygons (counter-clockwise, (N, 2)) intersect (separating-axis test)."""
    for poly in (p, q):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
        for n in normals:
            a, b = p @ n, q @ n
            if a.max() < b.min() or b.max() < a.min():
                return False
    return True


def polygon_distance(p: Polygon, q: Polygon) -> float:
    """Euclidean distance between two convex polygons (0 when they overlap), m."""
    if _convex_overlap(p, q):
        return 0.0
    best = math.inf
    for a, b in ((p, q), (q, p)):
        for i in range(len(b)):
            d = _point_segment_distance(a, b[i], b[(i + 1) % len(b)]).min()
            best = min(best, float(d))
    return best


def polygon_point_distance(p: Polygon, c: Sequence[float]) -> float:
    """Distance from a point to a convex polygon (0 inside), m."""
    pt = np.asarray(c, dtype=float)
    edges = np.roll(p, -1, axis=0) - p
    cross = edges[:, 0] * (pt[1] - p[:, 1]) - edges[:, 1] * (pt[0] - p[:, 0])
    if (cross >= 0.0).all():
        return 0.0
    return min(
        float(_point_segment_distance(pt[None, :], p[i], p[(i + 1) % len(p)])[0])
        for i in range(len(p))
    )


def obstacle_polygon(obs: Box) -> Polygon:
    return rect_corners(Rect(obs.x, obs.y, obs.size_x, obs.size_y, obs.yaw))


def rect_clearance(rect: Rect, world: WorldConfig) -> float:
    """Smallest distance from a world-frame rectangle to any obstacle or the map border, m.

    Negative when the rectangle sticks out of the map.
    """
    poly = rect_corners(rect)
    best = min(
        float(poly[:, 0].min()),
        float(world.size_x - poly[:, 0].max()),
        float(poly[:, 1].min()),
        float(world.size_y - poly[:, 1].max()),
    )
    for obs in world.obstacles:
        if isinstance(obs, Cylinder):
            d = polygon_point_distance(poly, (obs.x, obs.y)) - obs.radius
        else:
            d = polygon_distance(poly, obstacle_polygon(obs))
        best = min(best, d)
    return best


def footprint_clearance(
    rects: Iterable[Rect], pose: tuple[float, float, float], world: WorldConfig
) -> float:
    """Clearance (m) of body rectangles placed at a body pose (x, y, θ)."""
    return min(rect_clearance(r, world) for r in place_rects(rects, pose))
