"""Whole deployment, lockstep: simulated seconds per wall second, vs the in-process composition.

``python -m benchmarks.bench_deployment [--ticks N] [--quick]``

- **deployment**: ``tandem up`` on the default scenario (router + recorder + planner + MPC +
  two agents + simulator, each its own process, the recorder writing MCAP) — the rate is
  measured from ``sim/truth`` ticks seen by a subscriber, between the first tick and tick N.
- **in-process**: :class:`services.launcher.composition.Composition` — the same world,
  agents, MPC and planner called in one process, same scenario, same N ticks.

The ratio deployment / in-process is what the bus and the process split cost.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
import uuid

from benchmarks.machine import machine_summary
from common import config as cfg
from common import messages as m
from common.bus import Bus, BusConfig
from common.net import free_port
from services.launcher.composition import Composition


def in_process(scenario: cfg.Scenario, ticks: int) -> float:
    """Simulated s per wall s of the composition."""
    comp = Composition(scenario)
    g = scenario.world.goal
    assert g is not None
    comp.send_goal((g.x, g.y, g.yaw))
    t0 = time.perf_counter()
    comp.run(ticks)
    return ticks * scenario.model.T / (time.perf_counter() - t0)


def deployment(ticks: int) -> tuple[float, float]:
    """Simulated s per wall s of ``tandem up``, and its start-up time (s)."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    root = f"bench{uuid.uuid4().hex[:6]}"
    out = tempfile.mkdtemp(prefix="bench-deploy-")
    t_launch = time.perf_counter()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "services.launcher.up",
            "--endpoint",
            endpoint,
            "--root",
            root,
            "--out",
            out,
            "--quiet",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ},
    )
    seen: dict[int, float] = {}
    done = threading.Event()

    def on_truth(_key: str, truth: m.Truth) -> None:
        tick = truth.header.tick
        if tick in (1, ticks):
            seen[tick] = time.perf_counter()
        if tick >= ticks:
            done.set()

    try:
        deadline = time.monotonic() + 60
        bus = None
        while bus is None and time.monotonic() < deadline:
            try:
                bus = Bus(BusConfig(connect=(endpoint,), root=root), sender="bench")
            except Exception:
                time.sleep(0.3)
        assert bus is not None, "router did not come up"
        with bus:
            bus.subscribe(bus.keys.truth, m.Truth, on_truth, lambda *a: None)
            if not done.wait(timeout=ticks / 60 * 20 + 120):
                raise RuntimeError(f"deployment reached only {len(seen)} marks")
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(120)
    rate = (ticks - 1) / 60.0 / (seen[ticks] - seen[1])
    return rate, seen[1] - t_launch


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.bench_deployment", description=__doc__
    )
    parser.add_argument("--ticks", type=int, default=1800, help="ticks to measure (60 per sim s)")
    parser.add_argument("--quick", action="store_true", help="600 ticks")
    args = parser.parse_args(argv)
    ticks = 600 if args.quick else args.ticks
    scenario = cfg.load_scenario()
    bus_rate, startup = deployment(ticks)
    local_rate = in_process(scenario, ticks)
    print(machine_summary())
    print(f"default scenario, lockstep, {ticks} ticks ({ticks / 60:.0f} s of sim time)")
    print(
        f"  deployment (7 processes + router, recorded): {bus_rate:6.2f} sim s / wall s"
        f"  (start-up {startup:.1f} s)"
    )
    print(f"  in-process composition (no bus):            {local_rate:6.2f} sim s / wall s")
    print(f"  ratio deployment / in-process: {bus_rate / local_rate:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
