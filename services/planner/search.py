"""A* search over the object-centre lattice: the global planner of section 3.1.

``Planner(scenario).plan(start, goal)`` returns a collision-free path of the object's centre
(densified list of (x, y, θ)), its cost (duration, s) and the number of expansions.

The exact start and goal need not be lattice states: the start is joined to its nearest
lattice state and lattice states within ``planner.goal_tolerance_xy`` of the goal at its
nearest heading are joined to the exact goal; both joins are straight (x, y, θ)
interpolations checked against the map, and their durations are part of the cost (the goal
joins through a virtual goal node, so the optimum is over them too).

The heuristic (:mod:`services.planner.heuristic`) is admissible; the search weights it by
``planner.heuristic_weight`` w, so a path costs at most w × the optimum (w = 1: optimal A*).
The default w = 1.1 plans a 10 × 10 m map in tens of milliseconds instead of about a second,
at a few percent above the optimum (docs/benchmarks.md).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from common.config import Scenario
from common.geometry import wrap_angle
from common.world_map import WorldMap, inscribed_radius
from services.planner.errors import (
    GoalInCollision,
    GoalOutsideMap,
    NoPathFound,
    StartInCollision,
)
from services.planner.heuristic import DistanceMap
from services.planner.lattice import Lattice
from services.planner.primitives import (
    PRIMITIVES_DIR,
    PrimitiveSet,
    generate_primitives,
    load_primitives,
)

Pose = tuple[float, float, float]
HeuristicMode = Literal["full", "distance", "heading", "zero"]

_GOAL = -1
"""Virtual goal node id."""


@dataclass
class PlanResult:
    poses: list[Pose]
    """Densified path of the object centre: x, y (m), θ (rad), world; exact start and goal."""
    cost_s: float
    """Path duration at the pair's speeds, s (sum of primitive durations + joins)."""
    expansions: int
    """States expanded by the search."""
    primitives: list[str] = field(default_factory=list)
    """Kind of each lattice primitive along the path (``forward``, ``sidestep``, ...)."""
    lattice_states: list[Pose] = field(default_factory=list)
    """The lattice states visited, start to goal (before densification)."""


def _load_primitive_set(scenario: Scenario) -> PrimitiveSet:
    """The JSON table when it matches the scenario's lattice, else a freshly generated one."""
    pc = scenario.planner
    path = PRIMITIVES_DIR / pc.primitives
    if path.exists():
        ps = load_primitives(path)
        if abs(ps.resolution - pc.resolution) < 1e-12 and ps.headings == pc.headings:
            return ps
    return generate_primitives(pc.resolution, pc.headings)


class Planner:
    """Lattice A* planner for one scenario's world (map, footprint, primitives built once)."""

    def __init__(self, scenario: Scenario, primitives: PrimitiveSet | None = None) -> None:
        self.scenario = scenario
        pc = scenario.planner
        self.config = pc
        self.map = WorldMap.from_scenario(scenario)
        ps = primitives if primitives is not None else _load_primitive_set(scenario)
        self.lattice = Lattice.from_scenario(scenario, ps, self.map)
        self.distance_map = DistanceMap(
            self.map, inscribed_radius(scenario), pc.heuristic_resolution
        )
        self.v_max = max(scenario.gait.walking_speed, pc.sidestep_speed)

    # -- helpers -------------------------------------------------------------------------

    def join_duration(self, a: Pose, b: Pose) -> float:
        """Duration of a straight (x, y, θ) interpolation from a to b, s (primitive costing)."""
        mean = a[2] + 0.5 * wrap_angle(b[2] - a[2])
        dx, dy = b[0] - a[0], b[1] - a[1]
        c, s = math.cos(mean), math.sin(mean)
        along, lateral = c * dx + s * dy, -s * dx + c * dy
        trans = math.hypot(
            along / self.scenario.gait.walking_speed, lateral / self.config.sidestep_speed
        )
        return max(trans, abs(wrap_angle(b[2] - a[2])) / self.config.turn_rate)

    def _interpolate(self, a: Pose, b: Pose, step: float, yaw_step: float = 0.05) -> list[Pose]:
        """Poses from a to b (both included) every ≤ step m and ≤ yaw_step rad."""
        dth = wrap_angle(b[2] - a[2])
        n = max(
            1,
            math.ceil(math.hypot(b[0] - a[0], b[1] - a[1]) / step),
            math.ceil(abs(dth) / yaw_step),
        )
        return [
            (
                a[0] + (b[0] - a[0]) * k / n,
                a[1] + (b[1] - a[1]) * k / n,
                wrap_angle(a[2] + dth * k / n),
            )
            for k in range(n + 1)
        ]

    def motion_free(self, a: Pose, b: Pose) -> bool:
        """The footprint stays clear along a straight (x, y, θ) motion (half-cell sampling)."""
        res = self.map.resolution
        step = 0.5 * res
        poses = self._interpolate(a, b, step, yaw_step=step / 0.6)
        return not self.map.sweep_collides(self.lattice.footprint, poses)

    def pose_free(self, pose: Pose) -> bool:
        return not self.map.footprint_collides(self.lattice.footprint, pose)

    def start_state(self, start: Pose) -> tuple[int, float]:
        """Lattice state nearest to an exact start and the duration of the join to it, s."""
        lat, wm = self.lattice, self.map
        sx, sy = wm.cell_of(start[0], start[1])
        s0 = lat.state(sx, sy, lat.nearest_heading(start[2]))
        s0_pose = lat.pose(s0)
        if not lat.state_free(s0) or not self.motion_free(start, s0_pose):
            raise StartInCollision(
                f"start ({start[0]:.3f}, {start[1]:.3f}, {start[2]:.3f}) is too close to an "
                f"obstacle: its nearest lattice pose ({s0_pose[0]:.3f}, {s0_pose[1]:.3f}, "
                f"{s0_pose[2]:.3f}) is not reachable without collision"
            )
        return s0, self.join_duration(start, s0_pose)

    def goal_states(self, goal: Pose) -> dict[int, float]:
        """Lattice states that may end a path (goal's nearest heading, within
        ``goal_tolerance_xy``, joinable without collision) → join duration to the goal, s."""
        lat, wm, pc = self.lattice, self.map, self.config
        res = lat.resolution
        hg = lat.nearest_heading(goal[2])
        gcx, gcy = wm.cell_of(goal[0], goal[1])
        r = math.ceil(pc.goal_tolerance_xy / res)
        goal_join: dict[int, float] = {}
        for iy in range(gcy - r, gcy + r + 1):
            for ix in range(gcx - r, gcx + r + 1):
                if math.hypot(ix * res - goal[0], iy * res - goal[1]) > pc.goal_tolerance_xy:
                    continue
                if not (0 <= ix < wm.nx and 0 <= iy < wm.ny):
                    continue
                st = lat.state(ix, iy, hg)
                p = lat.pose(st)
                if lat.state_free(st) and self.motion_free(p, goal):
                    goal_join[st] = self.join_duration(p, goal)
        if not goal_join:
            raise GoalInCollision(
                f"goal ({goal[0]:.3f}, {goal[1]:.3f}, {goal[2]:.3f}): no collision-free lattice "
                f"pose within {pc.goal_tolerance_xy} m of it can be joined to it"
            )
        return goal_join

    # -- search --------------------------------------------------------------------------

    def plan(
        self,
        start: Pose,
        goal: Pose,
        heuristic: HeuristicMode = "full",
        weight: float | None = None,
    ) -> PlanResult:
        """Plan from ``start`` to ``goal`` (object centre x, y m, θ rad, world frame).

        ``heuristic``: ``full`` (2-D distance map and heading term), ``distance`` (2-D only),
        ``heading`` (heading term only) or ``zero`` (plain Dijkstra). ``weight`` (default
        ``planner.heuristic_weight``) inflates the heuristic: the cost is then at most
        ``weight`` times the optimum.
        Raises GoalOutsideMap, GoalInCollision, StartInCollision or NoPathFound.
        """
        lat, wm, pc = self.lattice, self.map, self.config
        start = (float(start[0]), float(start[1]), wrap_angle(float(start[2])))
        goal = (float(goal[0]), float(goal[1]), wrap_angle(float(goal[2])))
        if not wm.in_bounds(goal[0], goal[1]):
            raise GoalOutsideMap(
                f"goal ({goal[0]:.3f}, {goal[1]:.3f}) m is outside the map "
                f"[0, {wm.size_x}] x [0, {wm.size_y}] m"
            )
        if not self.pose_free(goal):
            raise GoalInCollision(
                f"goal ({goal[0]:.3f}, {goal[1]:.3f}, {goal[2]:.3f}) puts the robots or the table "
                f"within {wm.margin} m of an obstacle or the map border"
            )
        if not wm.in_bounds(start[0], start[1]) or not self.pose_free(start):
            raise StartInCollision(
                f"start ({start[0]:.3f}, {start[1]:.3f}, {start[2]:.3f}) puts the robots or the "
                f"table within {wm.margin} m of an obstacle or the map border"
            )
        s0, g0 = self.start_state(start)
        goal_join = self.goal_states(goal)
        hg = lat.nearest_heading(goal[2])

        # Heuristic tables: per padded cell (distance) and per heading (rotation), s.
        H = lat.headings
        w = pc.heuristic_weight if weight is None else float(weight)
        if heuristic in ("full", "distance"):
            # Distances to the exact goal, no tolerance: the join from a goal-set state to
            # the goal is part of the path cost (triangle inequality).
            lb = self.distance_map.lower_bound(goal[0], goal[1], 0.0)
            hcell = np.full(lat.n_cells, math.inf)
            grid = hcell.reshape(-1, lat.width)
            grid[lat.pad : lat.pad + wm.ny, lat.pad : lat.pad + wm.nx] = lb * (w / self.v_max)
            h_cell = hcell.tolist()
        else:
            h_cell = [0.0] * lat.n_cells
        dth = 2 * math.pi / H
        if heuristic in ("full", "heading"):
            # Each primitive costs ≥ |Δθ|/ω and the goal node needs heading hg exactly.
            steps = ((h - hg) % H for h in range(H))
            h_head = [w * min(k, H - k) * dth / pc.turn_rate for k in steps]
        else:
            h_head = [0.0] * H

        def h_of(s: int) -> float:
            c, hh = divmod(s, H)
            a, b = h_cell[c], h_head[hh]
            return a if a > b else b

        g: dict[int, float] = {s0: g0}
        parent: dict[int, tuple[int, int]] = {}
        # Ties on f pop the deepest state first (-g): fewer expansions on cost plateaus.
        heap: list[tuple[float, float, int]] = [(g0 + h_of(s0), -g0, s0)]
        best_goal = math.inf
        goal_parent = -2
        if s0 in goal_join:
            best_goal = g0 + goal_join[s0]
            goal_parent = s0
            heapq.heappush(heap, (best_goal, -best_goal, _GOAL))
        expansions = 0
        pop, push = heapq.heappop, heapq.heappush
        occ = lat.occupancy_flat
        tables = lat.tables
        reduceat = np.logical_or.reduceat
        flatnonzero = np.flatnonzero
        inf = math.inf
        budget = pc.max_expansions
        while heap:
            _, gs, s = pop(heap)
            if s == _GOAL:
                break
            gs = -gs
            if gs > g[s]:
                continue
            expansions += 1
            if expansions > budget:
                raise NoPathFound(
                    f"no path found within {budget} expansions (planner.max_expansions)"
                )
            cell, hh = divmod(s, H)
            t = tables[hh]
            free = flatnonzero(~reduceat(occ[cell + t.offsets], t.starts)).tolist()
            dcell, endh, cost, pidx = t.dcell, t.end_heading, t.cost, t.prim_index
            for i in free:
                nc = cell + dcell[i]
                ns = nc * H + endh[i]
                ng = gs + cost[i]
                if ng < g.get(ns, inf):
                    hc, hhh = h_cell[nc], h_head[endh[i]]
                    hv = hc if hc > hhh else hhh
                    if hv == inf:
                        continue
                    g[ns] = ng
                    parent[ns] = (s, pidx[i])
                    push(heap, (ng + hv, -ng, ns))
                    gj = goal_join.get(ns)
                    if gj is not None and ng + gj < best_goal:
                        best_goal = ng + gj
                        goal_parent = ns
                        push(heap, (best_goal, -best_goal, _GOAL))
        else:
            raise NoPathFound(
                f"no collision-free path from ({start[0]:.3f}, {start[1]:.3f}, {start[2]:.3f}) to "
                f"({goal[0]:.3f}, {goal[1]:.3f}, {goal[2]:.3f}) on the lattice "
                f"({expansions} states expanded)"
            )
        return self._build_result(start, goal, s0, goal_parent, parent, best_goal, expansions)

    def _build_result(
        self,
        start: Pose,
        goal: Pose,
        s0: int,
        last: int,
        parent: dict[int, tuple[int, int]],
        cost: float,
        expansions: int,
    ) -> PlanResult:
        lat = self.lattice
        chain = [last]
        kinds: list[str] = []
        prims: list[int] = []
        while chain[-1] != s0:
            prev, p = parent[chain[-1]]
            chain.append(prev)
            prims.append(p)
        chain.reverse()
        prims.reverse()
        step = self.config.path_step
        poses: list[Pose] = [start]
        states = [lat.pose(s) for s in chain]
        poses.extend(self._interpolate(start, states[0], step)[1:])
        for k, p in enumerate(prims):
            prim = lat.primitive(p)
            kinds.append(prim.kind)
            a = states[k]
            # The primitive's own (x, y, θ) interpolation, densified; θ kept continuous.
            b = (states[k + 1][0], states[k + 1][1], a[2] + prim.end_heading_delta)
            poses.extend(self._interpolate(a, b, step)[1:])
        poses.extend(self._interpolate(states[-1], goal, step)[1:])
        poses = [(x, y, wrap_angle(t)) for x, y, t in poses]
        return PlanResult(poses, cost, expansions, kinds, states)
