"""A* heuristic: 2-D obstacle-aware distance to the goal combined with a heading term.

The system footprint always contains a disc of radius r about the object centre
(:func:`common.world_map.inscribed_radius`). Every centre position along a collision-free
motion therefore lies in a fine cell whose centre is free for a disc of radius
``r − res·√2/2``. A coarse grid (``planner.heuristic_resolution``) marks a coarse cell free
when any of its fine cells is; a Dijkstra from the goal over free coarse cells (16-connected,
diagonal moves allowed across corners) gives a distance D ≈ the shortest centre path.

h(s) = max(D_lb / v_max, |Δθ| / ω) with D_lb = max(0, D/κ − c − tol, |p − g| − tol):
κ = 1.0275 bounds the excess of a 16-connected grid length over a Euclidean one, c the
distances of the state and of the goal to their coarse cell centres, tol a goal tolerance
(0 in the planner: paths end at the exact goal through a costed join). Each primitive
costs at least its distance over the fastest speed and its rotation over the turn rate
(:func:`services.planner.primitives.primitive_duration`), so h stays below the cost-to-go
(checked against a brute-force Dijkstra in the tests).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph

from common.arrays import Array, BoolArray
from common.world_map import WorldMap

GRID_EXCESS = 1.0 / math.cos(0.5 * math.atan2(1.0, 2.0))
"""κ: max over directions of a 16-connected grid length / Euclidean length (largest gap
between move directions is atan(1/2) ≈ 26.6°)."""


def disc_free_cells(world_map: WorldMap, radius: float) -> BoolArray:
    """Fine cells (ny, nx) whose centre is free for a disc of ``radius`` (grown cell cover)."""
    res = world_map.resolution
    r = max(radius - res * math.sqrt(0.5), 0.0) + res * math.sqrt(0.5)
    k = math.floor(r / res)
    d = np.arange(-k, k + 1)
    gx, gy = np.meshgrid(d, d)
    mask = np.hypot(gx, gy) * res <= r
    # Outside the map counts as occupied (border_value), as in the planner's padded grid.
    blocked = ndimage.binary_dilation(world_map.occupancy, structure=mask, border_value=1)
    return ~blocked


class DistanceMap:
    """Coarse free-space graph of a map (built once), searched from each goal.

    Coarse cell J groups k × k fine cells; its centre c_J is the centre of that block.
    """

    def __init__(self, world_map: WorldMap, disc_radius: float, coarse_resolution: float) -> None:
        self.res = res = world_map.resolution
        self.k = k = max(1, round(coarse_resolution / res))
        self.coarse_resolution = cr = k * res
        free = disc_free_cells(world_map, disc_radius)
        ny, nx = free.shape
        self.cny, self.cnx = cny, cnx = -(-ny // k), -(-nx // k)
        pad = np.zeros((cny * k, cnx * k), dtype=bool)
        pad[:ny, :nx] = free
        self.coarse_free = pad.reshape(cny, k, cnx, k).any(axis=(1, 3))
        self.fine_shape = (ny, nx)
        # Distance of each fine cell centre to its coarse cell centre, m.
        off = (np.arange(k) - 0.5 * (k - 1)) * res
        within = np.hypot(off[None, :], off[:, None])
        self.to_centre = np.tile(within, (cny, cnx))[:ny, :nx]
        # Adjacency (16-connected) of free coarse cells. A diagonal move may cut a corner; a
        # knight move needs one of the two cells it crosses free (permissive: admissible).
        steps: list[tuple[int, int, tuple[tuple[int, int], ...]]] = []
        for sx in (-1, 0, 1):
            for sy in (-1, 0, 1):
                if sx or sy:
                    steps.append((sx, sy, ()))
        for sx in (1, -1):
            for sy in (1, -1):
                steps.append((2 * sx, sy, ((sx, 0), (sx, sy))))
                steps.append((sx, 2 * sy, ((0, sy), (sx, sy))))
        cf = self.coarse_free
        # Pad with blocked cells so every step's source and target slices stay in bounds.
        pf = np.zeros((cny + 4, cnx + 4), dtype=bool)
        pf[2:-2, 2:-2] = cf

        def free_at(sx: int, sy: int) -> BoolArray:
            """Free-ness of cell (cx + sx, cy + sy) for every coarse cell (cy, cx)."""
            return pf[2 + sy : 2 + sy + cny, 2 + sx : 2 + sx + cnx]

        index = np.arange(cnx * cny).reshape(cny, cnx)
        rows, cols, weights = [], [], []
        for sx, sy, via in steps:
            ok = cf & free_at(sx, sy)
            if via:
                ok &= np.logical_or.reduce([free_at(vx, vy) for vx, vy in via])
            src = index[ok]
            rows.append(src)
            cols.append(src + sy * cnx + sx)
            weights.append(np.full(src.size, cr * math.hypot(sx, sy)))
        n = cnx * cny
        self.graph = sparse.csr_array(
            (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
        )
        """Directed coarse graph (edge weights in m), searched by scipy's Dijkstra."""

    def coarse_cell(self, x: float, y: float) -> tuple[int, int]:
        """Coarse cell (jx, jy) holding the fine cell nearest to a world point."""
        jx = min(max(round(x / self.res) // self.k, 0), self.cnx - 1)
        jy = min(max(round(y / self.res) // self.k, 0), self.cny - 1)
        return jx, jy

    def coarse_centre(self, jx: int, jy: int) -> tuple[float, float]:
        half = 0.5 * (self.k - 1)
        return (jx * self.k + half) * self.res, (jy * self.k + half) * self.res

    def distances(self, gx: float, gy: float) -> Array:
        """Grid distance (cny, cnx) from the goal's coarse cell centre, m (inf: unreachable)."""
        jx, jy = self.coarse_cell(gx, gy)
        dist = csgraph.dijkstra(self.graph, directed=True, indices=jy * self.cnx + jx)
        return dist.reshape(self.cny, self.cnx)

    def lower_bound(self, gx: float, gy: float, tolerance: float) -> Array:
        """Per fine cell (ny, nx): a lower bound of the centre path length to the goal, m.

        D(J)/κ bounds the free-space geodesic between coarse cell centres; the geodesic from
        a point p in J to the goal g is at least that minus |p − c_J| and |g − c_Jg| (the
        straight joins stay inside the free cells), minus the goal tolerance.
        """
        d = self.distances(gx, gy)
        jx, jy = self.coarse_cell(gx, gy)
        cgx, cgy = self.coarse_centre(jx, jy)
        goal_slack = math.hypot(gx - cgx, gy - cgy) + tolerance
        ny, nx = self.fine_shape
        fine = np.repeat(np.repeat(d / GRID_EXCESS, self.k, axis=0), self.k, axis=1)[:ny, :nx]
        # The straight-line distance is an exact lower bound too, and tighter in the open.
        xs = np.arange(nx) * self.res - gx
        ys = np.arange(ny) * self.res - gy
        euclid = np.hypot(xs[None, :], ys[:, None]) - tolerance
        fine = np.maximum(fine - self.to_centre - goal_slack, euclid)
        fine[np.isinf(d).repeat(self.k, axis=0).repeat(self.k, axis=1)[:ny, :nx]] = math.inf
        return np.maximum(fine, 0.0)
