"""Occupancy grid of a scenario's world and collision queries for oriented rectangles.

Shared by the planner (lattice footprint checks, section 3.1) and the robot agents (the
FSM checks every modified footstep against the map, section 7).

Grid convention: cell (ix, iy) is *centred* at (ix·res, iy·res) in the world frame
(metres, origin at the map corner), so round coordinates such as a start at (0.8, 0.7)
are lattice points. Arrays are indexed ``[iy, ix]``.

Conservative by construction, so that "no occupied cell under a shape" implies "the shape
keeps at least ``margin`` from every obstacle and from the map border":

- a cell is *occupied* when any point of it lies within ``margin`` of an obstacle or of
  the outside of the map, i.e. its centre lies within ``margin + res·√2/2``;
- a shape *covers* every cell it touches: cells whose centre lies in the shape grown by
  ``res·√2/2``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from common.arrays import Array, BoolArray, IntArray
from common.config import Box, Cylinder, Scenario, WorldConfig
from common.geometry import foot_corners


class Rect(NamedTuple):
    """An oriented rectangle in some body frame: centre (cx, cy), m; yaw, rad; full sizes, m."""

    cx: float
    cy: float
    length: float
    """Along the body x axis, m."""
    width: float
    """Along the body y axis, m."""
    yaw: float = 0.0


def system_footprint(scenario: Scenario) -> list[Rect]:
    """Footprint of the robot-object-robot system in the object frame (x = carrying axis).

    The table (``world.table``) at the centre, and each robot body (``planner.robot_depth``
    along the axis × ``planner.robot_width`` across) centred on its CoM at ∓L/2
    (``model.L``, common.pair). The body rectangle is symmetric, so robot 2 facing θ+π
    covers the same cells as a rectangle of heading θ.
    """
    table = scenario.world.table
    pc = scenario.planner
    half = 0.5 * scenario.model.L
    return [
        Rect(0.0, 0.0, table.length, table.width),
        Rect(-half, 0.0, pc.robot_depth, pc.robot_width),
        Rect(half, 0.0, pc.robot_depth, pc.robot_width),
    ]


def inscribed_radius(scenario: Scenario) -> float:
    """Radius of a disc about the object centre that the system footprint always contains, m.

    The table rectangle is part of the footprint and is centred on the object, so its
    half-width (or half-length) bounds the disc.
    """
    table = scenario.world.table
    return 0.5 * min(table.length, table.width)


def place_rects(rects: Iterable[Rect], pose: tuple[float, float, float]) -> list[Rect]:
    """Body-frame rectangles → world-frame rectangles for a body pose (x, y, θ)."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    return [
        Rect(x + c * r.cx - s * r.cy, y + s * r.cx + c * r.cy, r.length, r.width, th + r.yaw)
        for r in rects
    ]


def rect_corners(rect: Rect) -> Array:
    """The 4 corners (4, 2) of a world-frame rectangle, m (:func:`common.geometry.foot_corners`'s
    order: front-left, back-left, back-right, front-right)."""
    return np.array(foot_corners(rect.cx, rect.cy, rect.yaw, rect.length, rect.width))


def rect_cell_offsets(rect: Rect, resolution: float) -> IntArray:
    """Cells (dix, diy) touched by ``rect`` given relative to a cell centre at the origin.

    ``rect`` is expressed in world axes but relative to that cell centre, m. Returns an
    (N, 2) integer array; a cell is included when its centre lies in the rectangle grown by
    half a cell diagonal on each side (a superset of the touched cells).
    """
    grow = resolution * math.sqrt(0.5)
    hl, hw = 0.5 * rect.length + grow, 0.5 * rect.width + grow
    c, s = math.cos(rect.yaw), math.sin(rect.yaw)
    ex = abs(c) * hl + abs(s) * hw
    ey = abs(s) * hl + abs(c) * hw
    ix = np.arange(
        math.floor((rect.cx - ex) / resolution), math.ceil((rect.cx + ex) / resolution) + 1
    )
    iy = np.arange(
        math.floor((rect.cy - ey) / resolution), math.ceil((rect.cy + ey) / resolution) + 1
    )
    gx, gy = np.meshgrid(ix, iy)
    px = gx * resolution - rect.cx
    py = gy * resolution - rect.cy
    inside = (np.abs(c * px + s * py) <= hl) & (np.abs(-s * px + c * py) <= hw)
    return np.stack([gx[inside], gy[inside]], axis=1).astype(np.int64)


def unique_cells(cells: IntArray) -> IntArray:
    """Sorted unique rows of an (N, 2) integer cell array (fast 1-D key instead of axis=0)."""
    if len(cells) == 0:
        return cells.reshape(0, 2).astype(np.int64)
    cells = np.asarray(cells, dtype=np.int64)
    lo = cells.min(axis=0)
    span = int(cells[:, 1].max() - lo[1]) + 1
    key = np.unique((cells[:, 0] - lo[0]) * span + (cells[:, 1] - lo[1]))
    return np.stack([key // span + lo[0], key % span + lo[1]], axis=1)


def footprint_cell_offsets(
    rects: Iterable[Rect], pose: tuple[float, float, float], resolution: float
) -> IntArray:
    """Unique cells touched by body rectangles at a pose relative to a cell centre, (N, 2)."""
    parts = [rect_cell_offsets(r, resolution) for r in place_rects(rects, pose)]
    return unique_cells(np.concatenate(parts))


def swept_cell_offsets(rects: Iterable[Rect], poses: npt.ArrayLike, resolution: float) -> IntArray:
    """Unique cells (N, 2) touched by body rectangles at any of the body poses (M, 3).

    Vectorised over poses; poses are relative to a cell centre at the origin (as in
    :func:`rect_cell_offsets`, of which this is the union).
    """
    p = np.atleast_2d(np.asarray(poses, dtype=float))
    grow = resolution * math.sqrt(0.5)
    parts = []
    for r in rects:
        c, s = np.cos(p[:, 2] + r.yaw), np.sin(p[:, 2] + r.yaw)
        cpx = p[:, 0] + np.cos(p[:, 2]) * r.cx - np.sin(p[:, 2]) * r.cy
        cpy = p[:, 1] + np.sin(p[:, 2]) * r.cx + np.cos(p[:, 2]) * r.cy
        hl, hw = 0.5 * r.length + grow, 0.5 * r.width + grow
        k = math.ceil(math.hypot(hl, hw) / resolution) + 1
        d = np.arange(-k, k + 1)
        gx, gy = (a.ravel() for a in np.meshgrid(d, d))
        cx = np.rint(cpx / resolution).astype(np.int64)[:, None] + gx[None, :]
        cy = np.rint(cpy / resolution).astype(np.int64)[:, None] + gy[None, :]
        dx, dy = cx * resolution - cpx[:, None], cy * resolution - cpy[:, None]
        c, s = c[:, None], s[:, None]
        inside = (np.abs(c * dx + s * dy) <= hl) & (np.abs(-s * dx + c * dy) <= hw)
        parts.append(np.stack([cx[inside], cy[inside]], axis=1))
    return unique_cells(np.concatenate(parts))


def _obstacle_distance(obs: Box | Cylinder, px: Array, py: Array) -> Array:
    """Euclidean distance from points to the obstacle's 2-D shape (0 inside), m."""
    if isinstance(obs, Cylinder):
        return np.maximum(np.hypot(px - obs.x, py - obs.y) - obs.radius, 0.0)
    c, s = math.cos(obs.yaw), math.sin(obs.yaw)
    dx, dy = px - obs.x, py - obs.y
    lx = np.abs(c * dx + s * dy) - 0.5 * obs.size_x
    ly = np.abs(-s * dx + c * dy) - 0.5 * obs.size_y
    return np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))


class WorldMap:
    """Inflated occupancy grid of a :class:`WorldConfig` (boxes with yaw, cylinders, bounds).

    ``occupancy[iy, ix]`` is True when cell (ix, iy) is closer than ``margin`` (m) to an
    obstacle or to the outside of the map (see the module docstring for the conservative
    rounding). Queries are vectorised numpy lookups.
    """

    def __init__(self, world: WorldConfig, resolution: float, margin: float) -> None:
        if resolution <= 0.0:
            raise ValueError(f"resolution must be > 0, got {resolution}")
        self.world = world
        self.resolution = float(resolution)
        self.margin = float(margin)
        self.size_x = float(world.size_x)
        self.size_y = float(world.size_y)
        self.nx = math.floor(self.size_x / resolution + 1e-9) + 1
        self.ny = math.floor(self.size_y / resolution + 1e-9) + 1
        reach = self.margin + self.resolution * math.sqrt(0.5)
        xs = np.arange(self.nx) * self.resolution
        ys = np.arange(self.ny) * self.resolution
        px, py = np.meshgrid(xs, ys)
        # Distance to the outside of the map: the border acts as a wall.
        border = np.minimum(np.minimum(px, self.size_x - px), np.minimum(py, self.size_y - py))
        occ = border <= reach
        for obs in world.obstacles:
            occ |= _obstacle_distance(obs, px, py) <= reach
        self.occupancy: BoolArray = occ

    @classmethod
    def from_scenario(cls, scenario: Scenario, margin: float | None = None) -> WorldMap:
        """Grid at ``planner.resolution`` inflated by ``planner.safety_margin`` (or ``margin``)."""
        pc = scenario.planner
        return cls(scenario.world, pc.resolution, pc.safety_margin if margin is None else margin)

    # -- cells ---------------------------------------------------------------------------

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """Nearest cell (ix, iy) of a world point (may lie outside the grid)."""
        return round(x / self.resolution), round(y / self.resolution)

    def in_bounds(self, x: float, y: float) -> bool:
        """Point inside the map rectangle [0, size_x] × [0, size_y], m."""
        return 0.0 <= x <= self.size_x and 0.0 <= y <= self.size_y

    def occupied_cells(self, cells: IntArray) -> BoolArray:
        """Occupancy of (N, 2) integer cells (ix, iy); cells outside the grid are occupied."""
        ix, iy = cells[:, 0], cells[:, 1]
        inside = (ix >= 0) & (ix < self.nx) & (iy >= 0) & (iy < self.ny)
        out = np.ones(len(cells), dtype=bool)
        out[inside] = self.occupancy[iy[inside], ix[inside]]
        return out

    def point_occupied(self, x: float, y: float) -> bool:
        """The cell under a world point is occupied (outside the map counts as occupied)."""
        ix, iy = self.cell_of(x, y)
        return bool(self.occupied_cells(np.array([[ix, iy]]))[0])

    # -- shapes --------------------------------------------------------------------------

    def rect_collides(self, rect: Rect) -> bool:
        """A world-frame oriented rectangle touches an occupied cell."""
        offsets = rect_cell_offsets(rect, self.resolution)
        return bool(self.occupied_cells(offsets).any())

    def foot_collides(self, x: float, y: float, yaw: float, length: float, width: float) -> bool:
        """A foot sole (length × width, m) at (x, y, yaw) touches an occupied cell."""
        return self.rect_collides(Rect(x, y, length, width, yaw))

    def rects_collide(self, poses: npt.ArrayLike, length: float, width: float) -> BoolArray:
        """Vectorised :meth:`foot_collides` over poses (N, 3) of equal rectangles → (N,) bool."""
        p = np.atleast_2d(np.asarray(poses, dtype=float))
        res = self.resolution
        grow = res * math.sqrt(0.5)
        hl, hw = 0.5 * length + grow, 0.5 * width + grow
        k = math.ceil(math.hypot(hl, hw) / res) + 1
        d = np.arange(-k, k + 1)
        gx, gy = np.meshgrid(d, d)
        gx, gy = gx.ravel(), gy.ravel()
        ix0 = np.rint(p[:, 0] / res).astype(np.int64)
        iy0 = np.rint(p[:, 1] / res).astype(np.int64)
        cx = ix0[:, None] + gx[None, :]
        cy = iy0[:, None] + gy[None, :]
        dx = cx * res - p[:, 0:1]
        dy = cy * res - p[:, 1:2]
        c, s = np.cos(p[:, 2:3]), np.sin(p[:, 2:3])
        inside = (np.abs(c * dx + s * dy) <= hl) & (np.abs(-s * dx + c * dy) <= hw)
        cells = np.stack([cx.ravel(), cy.ravel()], axis=1)
        occ = self.occupied_cells(cells).reshape(cx.shape)
        return (occ & inside).any(axis=1)

    def footprint_collides(self, rects: Iterable[Rect], pose: tuple[float, float, float]) -> bool:
        """Body rectangles (e.g. :func:`system_footprint`) at a body pose touch an occupied cell."""
        return self.sweep_collides(rects, [pose])

    def sweep_collides(self, rects: Iterable[Rect], poses: npt.ArrayLike) -> bool:
        """Body rectangles at any of the body poses (M, 3) touch an occupied cell (the cells
        of :func:`swept_cell_offsets`, as the lattice's precomputed checks use)."""
        return bool(self.occupied_cells(swept_cell_offsets(rects, poses, self.resolution)).any())
