"""Simulator throughput: the world alone vs a full tick with sensor/truth JSON encoding.

    python -m benchmarks.bench_sim [--quick]

Prints simulated seconds per wall second of SimWorld.step (physics, 10 substeps per tick)
and the per-tick cost when the tick also builds and encodes both Sensors and the Truth
(common.messages.encode), and the ratio between the two (the peer measured in the same run).

The two loops run in alternating blocks of 100 ticks on one world (both robots holding their
start poses), so a change in the machine's load hits both alike. Besides the mean over all
blocks, the best block is printed: on a shared machine it is the better estimate of the code's
own cost.
"""

from __future__ import annotations

import argparse
import time

from common.config import load_scenario
from common.messages import ComCmd, encode, header
from common.pair import robot_pose
from services.simulator.sim import SimWorld


def _commands(world: SimWorld) -> dict[int, ComCmd]:
    """Both robots holding their start poses (one fixed command for the whole run)."""
    sc = world.scenario
    c = (sc.world.start.x, sc.world.start.y, sc.world.start.yaw)
    cmds = {}
    for r in (1, 2):
        x, y, yaw = robot_pose(c, sc.model.L, r)
        cmds[r] = ComCmd(
            header=header(0.0, 0, "bench", 0),
            robot=r,
            com=[x, y],
            com_vel=[0.0, 0.0],
            com_acc=[0.0, 0.0],
            yaw=yaw,
        )
    return cmds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="300 ticks instead of 3000")
    args = parser.parse_args(argv)
    n = 300 if args.quick else 3000
    block = 100
    world = SimWorld(load_scenario())
    cmds = [_commands(world)]  # commands are built outside the timed loops

    world_blocks: list[float] = []
    full_blocks: list[float] = []
    nbytes = 0
    for _ in range(n // block):
        t0 = time.perf_counter()
        for _ in range(block):
            world.step(cmds[0])
        world_blocks.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        for _ in range(block):
            world.step(cmds[0])
            for r in (1, 2):
                s = world.sensors(r)
                nbytes += len(encode(s)) if s is not None else 0
            nbytes += len(encode(world.truth()))
        full_blocks.append(time.perf_counter() - t0)
    ticks = block * len(world_blocks)
    world_only, full = sum(world_blocks), sum(full_blocks)
    best_world, best_full = min(world_blocks) / block, min(full_blocks) / block

    T = world.T
    print(f"ticks: {ticks} + {ticks} (T = {T * 1000:.2f} ms, {world.substeps} physics substeps)")
    print(
        f"world alone:            {1e6 * world_only / ticks:8.1f} us/tick  "
        f"{ticks * T / world_only:6.1f} sim s per wall s   (best block {1e6 * best_world:6.1f})"
    )
    print(
        f"tick + sensors + truth: {1e6 * full / ticks:8.1f} us/tick  "
        f"{ticks * T / full:6.1f} sim s per wall s   (best block {1e6 * best_full:6.1f})"
        f"  ({nbytes / ticks:.0f} JSON bytes/tick)"
    )
    print(f"ratio full / world alone: {full / world_only:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
