"""The state lattice over the object's centre (x, y, θ) with precomputed footprint checks.

State id: ``cell * H + h`` where ``cell`` is the flat index of a cell in a *padded* copy of
the occupancy grid (pad of occupied cells around the map, so a footprint lookup never needs
a bounds check) and ``h`` the heading index (H headings).

For each (heading, primitive) the cells swept by the whole system footprint along the
primitive's sampled poses are precomputed as flat-index offsets, minus the cells of the
start footprint (already known free when a state is expanded). Checking all primitives of
an expansion is then one numpy gather plus one ``logical_or.reduceat``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from common.arrays import BoolArray, IntArray
from common.config import Scenario
from common.world_map import (
    Rect,
    WorldMap,
    footprint_cell_offsets,
    swept_cell_offsets,
    system_footprint,
)
from services.planner.primitives import Primitive, PrimitiveSet, primitive_duration


@dataclass(frozen=True)
class _HeadingTable:
    offsets: IntArray
    """Concatenated flat cell offsets of every primitive's swept-minus-start cells."""
    starts: IntArray
    """Segment start of each primitive in ``offsets`` (for reduceat)."""
    dcell: tuple[int, ...]
    """Flat cell offset of each primitive's end."""
    end_heading: tuple[int, ...]
    cost: tuple[float, ...]
    """Primitive duration, s."""
    prim_index: tuple[int, ...]
    """Index into :attr:`Lattice.primitives`."""


class Lattice:
    """Lattice graph of a world map, system footprint and primitive set.

    ``speeds`` (walking, sidestep in m/s; turn rate in rad/s) give primitive costs (s).
    """

    def __init__(
        self,
        world_map: WorldMap,
        footprint: list[Rect],
        primitives: PrimitiveSet,
        walking_speed: float,
        sidestep_speed: float,
        turn_rate: float,
    ) -> None:
        if abs(primitives.resolution - world_map.resolution) > 1e-12:
            raise ValueError("primitive resolution differs from the map resolution")
        self.map = world_map
        self.footprint = footprint
        self.primitives = primitives.primitives
        self.headings = H = primitives.headings
        self.resolution = res = world_map.resolution
        self.walking_speed = walking_speed
        self.sidestep_speed = sidestep_speed
        self.turn_rate = turn_rate

        # Cells of the footprint at each lattice heading, and swept cells per primitive.
        start_cells = [
            footprint_cell_offsets(footprint, (0.0, 0.0, 2 * math.pi * h / H), res)
            for h in range(H)
        ]
        swept: list[IntArray] = []
        for p in self.primitives:
            swept.append(swept_cell_offsets(footprint, p.samples, res))
        reach = max(int(np.abs(c).max()) for c in swept + start_cells)
        self.pad = pad = reach + 1
        self.width = W = world_map.nx + 2 * pad
        occ = np.ones((world_map.ny + 2 * pad, W), dtype=bool)
        occ[pad : pad + world_map.ny, pad : pad + world_map.nx] = world_map.occupancy
        self.occupancy_flat: BoolArray = occ.ravel()
        self.n_cells = occ.size

        def flat(cells: IntArray) -> IntArray:
            return cells[:, 1] * W + cells[:, 0]

        self.start_offsets = [flat(c) for c in start_cells]
        tables: list[_HeadingTable] = []
        for h in range(H):
            start_set = set(self.start_offsets[h].tolist())
            offs: list[IntArray] = []
            dcell, end_h, cost, index = [], [], [], []
            for i, p in enumerate(self.primitives):
                if p.start_heading != h:
                    continue
                new = np.array(sorted(set(flat(swept[i]).tolist()) - start_set), dtype=np.int64)
                if new.size == 0:
                    # reduceat needs a non-empty segment; a start cell is free anyway.
                    new = self.start_offsets[h][:1]
                offs.append(new)
                dcell.append(p.dy * W + p.dx)
                end_h.append((h + p.dh) % H)
                cost.append(primitive_duration(p, walking_speed, sidestep_speed, turn_rate, res))
                index.append(i)
            lengths = np.array([len(o) for o in offs], dtype=np.int64)
            starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
            tables.append(
                _HeadingTable(
                    np.concatenate(offs),
                    starts,
                    tuple(dcell),
                    tuple(end_h),
                    tuple(cost),
                    tuple(index),
                )
            )
        self.tables = tables

    @classmethod
    def from_scenario(
        cls, scenario: Scenario, primitives: PrimitiveSet, world_map: WorldMap | None = None
    ) -> Lattice:
        pc, gait = scenario.planner, scenario.gait
        wm = world_map if world_map is not None else WorldMap.from_scenario(scenario)
        return cls(
            wm,
            system_footprint(scenario),
            primitives,
            gait.walking_speed,
            pc.sidestep_speed,
            pc.turn_rate,
        )

    # -- state <-> pose ------------------------------------------------------------------

    def cell_index(self, ix: int, iy: int) -> int:
        """Padded flat index of grid cell (ix, iy)."""
        return (iy + self.pad) * self.width + (ix + self.pad)

    def state(self, ix: int, iy: int, h: int) -> int:
        return self.cell_index(ix, iy) * self.headings + (h % self.headings)

    def decode(self, state: int) -> tuple[int, int, int]:
        """State id → (ix, iy, h)."""
        cell, h = divmod(state, self.headings)
        iy, ix = divmod(cell, self.width)
        return ix - self.pad, iy - self.pad, h

    def pose(self, state: int) -> tuple[float, float, float]:
        """World pose (x, y m; θ rad in [0, 2π)) of a state."""
        ix, iy, h = self.decode(state)
        return ix * self.resolution, iy * self.resolution, 2 * math.pi * h / self.headings

    def nearest_heading(self, theta: float) -> int:
        return round((theta % (2 * math.pi)) / (2 * math.pi / self.headings)) % self.headings

    # -- checks --------------------------------------------------------------------------

    def state_free(self, state: int) -> bool:
        """The system footprint at this state touches no occupied cell."""
        cell, h = divmod(state, self.headings)
        idx = cell + self.start_offsets[h]
        if idx.min() < 0 or idx.max() >= self.n_cells:
            return False
        return not bool(self.occupancy_flat[idx].any())

    def successors(self, state: int) -> list[tuple[int, float, int]]:
        """Collision-free successors of a *free* state: (next state, cost s, primitive index)."""
        cell, h = divmod(state, self.headings)
        t = self.tables[h]
        blocked = np.logical_or.reduceat(self.occupancy_flat[cell + t.offsets], t.starts)
        H = self.headings
        return [
            ((cell + t.dcell[i]) * H + t.end_heading[i], t.cost[i], t.prim_index[i])
            for i in np.flatnonzero(~blocked).tolist()
        ]

    def primitive(self, index: int) -> Primitive:
        return self.primitives[index]
