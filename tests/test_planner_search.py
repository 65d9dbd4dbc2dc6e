"""Lattice A* planner: collision-free paths, optimality, the corridor manoeuvre, refusals."""

from __future__ import annotations

import heapq
import itertools
import math

import msgspec
import pytest

from common.config import SCENARIO_DIR, Box, Cylinder, Pose2D, Scenario, WorldConfig, load_scenario
from common.geometry import wrap_angle
from common.world_map import system_footprint
from services.planner.errors import (
    GoalInCollision,
    GoalOutsideMap,
    NoPathFound,
    StartInCollision,
)
from services.planner.exact import footprint_clearance
from services.planner.search import Planner

RES = 0.025


def _pose(p: Pose2D) -> tuple[float, float, float]:
    return (p.x, p.y, p.yaw)


def _scenario(world: WorldConfig) -> Scenario:
    base = load_scenario()  # keeps the default's L = 0.8 m and table
    return msgspec.structs.replace(
        base, world=msgspec.structs.replace(world, table=base.world.table)
    )


def _min_clearance_along(poses, scenario, step=0.005, yaw_step=0.005) -> float:
    """Exact (grid-free) clearance of the footprint along the path, re-sampled finer."""
    rects = system_footprint(scenario)
    best = math.inf
    for a, b in itertools.pairwise(poses):
        dth = wrap_angle(b[2] - a[2])
        n = max(1, math.ceil(math.dist(a[:2], b[:2]) / step), math.ceil(abs(dth) / yaw_step))
        for k in range(n + (b is poses[-1])):
            t = k / n
            p = (a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + dth * t)
            best = min(best, footprint_clearance(rects, p, scenario.world))
    return best


def _brute_force_cost(planner: Planner, start, goal) -> float:
    """Plain Dijkstra over the same lattice (successors, start and goal joins)."""
    lat = planner.lattice
    s0, g0 = planner.start_state(start)
    goals = planner.goal_states(goal)
    dist = {s0: g0}
    heap = [(g0, s0)]
    best = math.inf
    while heap:
        d, s = heapq.heappop(heap)
        if d > dist[s]:
            continue
        if d >= best:
            break
        if s in goals:
            best = min(best, d + goals[s])
        for ns, c, _ in lat.successors(s):
            if d + c < dist.get(ns, math.inf):
                dist[ns] = d + c
                heapq.heappush(heap, (d + c, ns))
    return best


@pytest.fixture(scope="module")
def default_plan():
    sc = load_scenario()
    planner = Planner(sc)
    return sc, planner, planner.plan(_pose(sc.world.start), _pose(sc.world.goal))


def test_default_scenario_path_joins_exact_start_and_goal(default_plan):
    sc, _, res = default_plan
    assert res.poses[0] == pytest.approx(_pose(sc.world.start))
    assert res.poses[-1][:2] == pytest.approx(_pose(sc.world.goal)[:2])
    assert wrap_angle(res.poses[-1][2] - sc.world.goal.yaw) == pytest.approx(0.0, abs=1e-9)
    assert res.cost_s > 0 and res.expansions > 0
    # Densified: consecutive poses within path_step (m) and 0.05 rad.
    for a, b in itertools.pairwise(res.poses):
        assert math.dist(a[:2], b[:2]) <= sc.planner.path_step + 1e-9
        assert abs(wrap_angle(b[2] - a[2])) <= 0.05 + 1e-9


def test_default_scenario_path_is_collision_free_under_an_exact_finer_check(default_plan):
    sc, _, res = default_plan
    # The grid guarantees the margin at poses half a cell of motion apart; in between a
    # footprint point is at most a quarter cell from a checked one: allow half a cell.
    assert _min_clearance_along(res.poses, sc) >= sc.planner.safety_margin - 0.5 * RES


SMALL_WORLDS = [
    WorldConfig(
        size_x=2.6,
        size_y=2.0,
        obstacles=[Cylinder(x=1.3, y=1.0, radius=0.15)],
        start=Pose2D(x=0.7, y=0.5),
        goal=Pose2D(x=1.9, y=1.5, yaw=0.0),
    ),
    WorldConfig(
        size_x=2.4,
        size_y=2.2,
        obstacles=[Box(x=1.2, y=0.9, yaw=0.5, size_x=0.3, size_y=0.2)],
        start=Pose2D(x=0.7, y=0.5),
        goal=Pose2D(x=1.6, y=1.6, yaw=1.5708),
    ),
    WorldConfig(
        size_x=2.2,
        size_y=1.8,
        obstacles=[],
        start=Pose2D(x=0.8, y=0.6, yaw=0.3),
        goal=Pose2D(x=1.3, y=1.1, yaw=-0.4),
    ),
]


@pytest.mark.parametrize("world", SMALL_WORLDS, ids=["cylinder", "yawed-box", "empty-offgrid"])
def test_astar_cost_equals_brute_force_dijkstra_on_small_maps(world):
    sc = _scenario(world)
    planner = Planner(sc)
    start, goal = _pose(world.start), _pose(world.goal)
    res = planner.plan(start, goal, weight=1.0)
    reference = _brute_force_cost(planner, start, goal)
    assert res.cost_s == pytest.approx(reference, rel=1e-9)
    # The built-in zero-heuristic mode is the same Dijkstra, with more expansions.
    zero = planner.plan(start, goal, heuristic="zero")
    assert zero.cost_s == pytest.approx(reference, rel=1e-9)
    assert res.expansions <= zero.expansions


def test_weighted_astar_cost_is_within_its_bound(default_plan):
    sc, planner, default = default_plan
    start, goal = _pose(sc.world.start), _pose(sc.world.goal)
    optimal = planner.plan(start, goal, weight=1.0)
    w = sc.planner.heuristic_weight
    assert w > 1.0  # the service's default trades a bounded excess for speed
    assert optimal.cost_s - 1e-9 <= default.cost_s <= w * optimal.cost_s
    fast = planner.plan(start, goal, weight=1.5)
    assert optimal.cost_s - 1e-9 <= fast.cost_s <= 1.5 * optimal.cost_s
    assert fast.expansions < optimal.expansions


def test_narrow_corridor_forces_sidestep_then_turn_and_is_found():
    sc = load_scenario(SCENARIO_DIR / "corridor.toml")
    # The corridor (0.6 m) is narrower than the pair (robot back to back).
    assert sc.model.L + sc.planner.robot_depth > 0.6
    planner = Planner(sc)
    res = planner.plan(_pose(sc.world.start), _pose(sc.world.goal))
    kinds = res.primitives
    # Boxed in the alcove, the pair can only sidestep before it may turn.
    assert kinds[0] == "sidestep"
    assert "turn" in kinds and kinds.index("turn") > 0
    # With its centre well inside the corridor (walls at 2.4 < y < 3.2) the carrying axis
    # lies along it, θ = ±π/2 (tolerance below one heading step, 0.39 rad).
    inside = [p for p in res.poses if 2.6 < p[1] < 3.0]
    assert inside
    for p in inside:
        assert abs(abs(wrap_angle(p[2])) - math.pi / 2) < 0.2, p
    # And it turns back to the goal heading θ = 0.
    assert abs(wrap_angle(res.poses[-1][2])) < 1e-9
    assert _min_clearance_along(res.poses, sc) >= sc.planner.safety_margin - 0.5 * RES


def test_goal_outside_the_map_is_refused_with_a_clear_reason(default_plan):
    sc, planner, _ = default_plan
    with pytest.raises(GoalOutsideMap, match="outside the map"):
        planner.plan(_pose(sc.world.start), (3.5, 1.0, 0.0))


def test_goal_on_an_obstacle_is_refused(default_plan):
    sc, planner, _ = default_plan
    with pytest.raises(GoalInCollision, match=r"goal .* obstacle"):
        planner.plan(_pose(sc.world.start), (1.6, 1.35, 0.0))  # the central box


def test_start_on_an_obstacle_is_refused(default_plan):
    sc, planner, _ = default_plan
    with pytest.raises(StartInCollision, match=r"start .* obstacle"):
        planner.plan((0.6, 2.3, 0.0), _pose(sc.world.goal))  # the column


def test_goal_behind_a_closed_wall_gives_no_path():
    world = WorldConfig(
        size_x=3.0, size_y=1.6, obstacles=[Box(x=1.5, y=0.8, size_x=0.1, size_y=1.6)]
    )
    planner = Planner(_scenario(world))
    with pytest.raises(NoPathFound, match="no collision-free path"):
        planner.plan((0.7, 0.8, math.pi / 2), (2.3, 0.8, math.pi / 2))


def test_start_already_at_the_goal_gives_a_trivial_path(default_plan):
    sc, planner, _ = default_plan
    start = _pose(sc.world.start)
    res = planner.plan(start, start)
    assert res.cost_s == pytest.approx(0.0, abs=1e-9)
    assert res.poses[0] == pytest.approx(start) and res.poses[-1] == pytest.approx(start)
