"""Lattice planner benchmark: planning time and expansions on random 10 × 10 m maps.

30 random obstacles (boxes with yaw and cylinders, seeded), start near one corner, goal at
the far corner, 2.5 cm cells and 16 headings (the defaults). Map/lattice construction is
timed separately from planning (the service builds it once per scenario), and each map gets
one untimed warm-up plan before the timed ones.

Modes: the planner's default (``planner.heuristic_weight`` of the default scenario), optimal
A* (weight 1) and weighted A* (w = 1.1, 1.2, 1.5: cost within 10, 20, 50 % of the optimum).
Peers, measured in the same run on the same maps: the same search with a 2-D-only heuristic
(the obstacle-aware distance term without the heading term), the optimal search against the
default one, and with ``--dijkstra`` plain Dijkstra (zero heuristic) on the first map.

    python -m benchmarks.bench_planner [--quick] [--maps N] [--seed S] [--dijkstra]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import msgspec
import numpy as np

from benchmarks.machine import machine_summary
from campaign.rooms import random_obstacles
from common.config import Scenario, WorldConfig, load_scenario
from services.planner.errors import PlanningError
from services.planner.search import Planner

START = (0.8, 0.8, 0.0)
GOAL = (9.2, 9.2, math.pi / 2)


def random_scenario(seed: int, n_obstacles: int = 30, size: float = 10.0) -> Scenario:
    """A 10 × 10 m world with seeded random obstacles, kept clear of start and goal."""
    rng = np.random.default_rng(seed)
    clear = (START[:2], GOAL[:2])
    obstacles = random_obstacles(rng, n_obstacles, size, size, clear, clearance=1.5, border=0.5)
    # The default scenario's pair and table (L = 0.8 m), on the random world.
    base = load_scenario()
    world = WorldConfig(size_x=size, size_y=size, obstacles=obstacles, table=base.world.table)
    return msgspec.structs.replace(base, world=world, name=f"bench-{seed}")


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


MODES = (
    # (label, heuristic, weight); weight None = the scenario's planner.heuristic_weight
    ("default A* (planner.heuristic_weight)", "full", None),
    ("peer: default weight, 2-D only", "distance", None),
    ("A* optimal (w=1), 2-D+heading", "full", 1.0),
    ("peer: A* optimal, 2-D only", "distance", 1.0),
    ("A* w=1.1 (cost <= 1.1 opt)", "full", 1.1),
    ("A* w=1.2 (cost <= 1.2 opt)", "full", 1.2),
    ("A* w=1.5 (cost <= 1.5 opt)", "full", 1.5),
)
OPTIMAL = MODES[2][0]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 maps, 1 plan per mode")
    ap.add_argument("--maps", type=int, default=10)
    ap.add_argument("--reps", type=int, default=2, help="plans per map and mode (timing repeats)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--dijkstra", action="store_true", help="also plain Dijkstra on map 0")
    args = ap.parse_args(argv)
    maps, reps = (2, 1) if args.quick else (args.maps, args.reps)

    build_s: list[float] = []
    times: dict[str, list[float]] = {label: [] for label, _, _ in MODES}
    exps: dict[str, list[int]] = {label: [] for label, _, _ in MODES}
    costs: dict[str, list[float]] = {label: [] for label, _, _ in MODES}
    failures = 0
    for m in range(maps):
        sc = random_scenario(args.seed + m)
        t0 = time.perf_counter()
        planner = Planner(sc)
        build_s.append(time.perf_counter() - t0)
        # One untimed plan first: the service's process is warm after its first goal (the
        # first plan of a fresh Planner costs ~10 ms more, whatever the mode).
        planner.plan(START, GOAL, weight=1.5)
        for label, heuristic, weight in MODES:
            for _ in range(reps):
                t0 = time.perf_counter()
                try:
                    res = planner.plan(START, GOAL, heuristic=heuristic, weight=weight)
                except PlanningError as exc:
                    failures += 1
                    print(f"map {m} {label}: {exc}")
                    break
                times[label].append(time.perf_counter() - t0)
            else:
                exps[label].append(res.expansions)
                costs[label].append(res.cost_s)
        if args.dijkstra and m == 0:
            t0 = time.perf_counter()
            res = planner.plan(START, GOAL, heuristic="zero")
            dt = time.perf_counter() - t0
            opt = costs[OPTIMAL][0]
            print(
                f"plain Dijkstra (zero heuristic), map 0: {dt * 1e3:.0f} ms, "
                f"{res.expansions} expansions, cost {res.cost_s:.2f} s (A*: {opt:.2f} s); "
                f"ratio Dijkstra/A* time x{dt / times[OPTIMAL][0]:.1f}"
            )

    print(machine_summary())
    print(
        f"{maps} maps x {reps} plans per mode; 10 x 10 m, 30 obstacles, start {START[:2]} -> "
        f"goal {GOAL[:2]}; {sc.planner.resolution} m cells ({planner.map.nx} x "
        f"{planner.map.ny}), {sc.planner.headings} headings, "
        f"{len(planner.lattice.primitives)} primitives; "
        f"default planner.heuristic_weight = {sc.planner.heuristic_weight}"
    )
    print(
        f"build (map + lattice + coarse graph), once per scenario: p50 "
        f"{statistics.median(build_s) * 1e3:.0f} ms"
    )
    for label, _, _ in MODES:
        if times[label]:
            print(
                f"{label:38s} plan p50 {_pct(times[label], 50) * 1e3:7.1f} ms  "
                f"p99 {_pct(times[label], 99) * 1e3:7.1f} ms  expansions p50 "
                f"{statistics.median(exps[label]):7.0f}  max {max(exps[label]):7d}  "
                f"cost p50 {statistics.median(costs[label]):6.1f} s"
            )
    for a, b in ((MODES[0][0], MODES[1][0]), (MODES[2][0], MODES[3][0]), (OPTIMAL, MODES[0][0])):
        if times[a] and times[b]:
            print(
                f"ratio [{b}] / [{a}]: time p50 x{_pct(times[b], 50) / _pct(times[a], 50):.3f},"
                f" expansions p50 x{statistics.median(exps[b]) / statistics.median(exps[a]):.3f}"
            )
    for label, heuristic, weight in MODES:
        if heuristic == "full" and weight != 1.0 and costs[OPTIMAL] and costs[label]:
            excess = max(w / o for w, o in zip(costs[label], costs[OPTIMAL], strict=True))
            print(f"[{label}] cost / optimal cost: max x{excess:.3f}")
    print(f"failures {failures}")
    return 0 if failures == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
