"""Real-time mode: tick latency (sensors published → all commands received) and deadline misses.

``python -m benchmarks.bench_realtime [--minutes 5] [--quick] [--placement FILE]``

Runs ``tandem up --realtime`` on the default scenario (walking to its goal) for the given
wall time and reads the simulator's status: its latency percentiles (µs) over every tick
whose commands all arrived, and how many ticks missed their 1/60 s deadline. The peer is
the deadline itself: the ratio p99 / T says how much of the budget the loop uses.

With ``--placement FILE`` (root: network namespaces) the same run goes on that placement
too, one after the other for the same wall time, e.g. ``placements/fig2_wifi.toml``: Fig. 2
with each robot's Wi-Fi at 5 ± 3 ms and 1 % loss. Its latency is then also given as a ratio
to the single-host run's (the peer measured in the same invocation), and both say whether
the pair reached the goal (from the recorded MCAP).
"""

from __future__ import annotations

import argparse
import json
import re
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

from benchmarks.machine import machine_summary
from common import config as cfg
from common import messages as m
from common.bus import Bus, BusConfig
from common.keys import OPERATOR
from common.net import free_port
from services.recorder.analysis import analyse

T_US = 1e6 / 60
"""The control period, µs: every tick's deadline."""


@dataclass
class Measured:
    """One real-time run's figures."""

    name: str
    counters: dict[str, float]
    reached: bool
    goal_error_m: float

    @property
    def p50_ms(self) -> float:
        return self.counters.get("latency_p50_us", 0.0) / 1000

    @property
    def p99_ms(self) -> float:
        return self.counters.get("latency_p99_us", 0.0) / 1000

    def lines(self) -> list[str]:
        c = self.counters
        ticks, misses = int(c.get("ticks", 0)), int(c.get("deadline_misses", 0))
        share = 100.0 * misses / ticks if ticks else 0.0
        goal = "reached" if self.reached else "NOT reached"
        return [
            f"{self.name}: {ticks} ticks",
            f"  tick latency p50 {self.p50_ms:.2f} ms  p99 {self.p99_ms:.2f} ms"
            f"  (deadline {T_US / 1000:.2f} ms; p99 / deadline {self.p99_ms * 1000 / T_US:.2f})",
            f"  deadline misses {misses} of {ticks} ticks ({share:.2f} %)",
            f"  goal {goal} (table {self.goal_error_m * 100:.1f} cm from it)",
        ]


def _found(pattern: str, log: Path, timeout: float) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        hit = re.search(pattern, log.read_text(errors="replace"))
        if hit:
            return hit.group(1)
        time.sleep(0.5)
    raise RuntimeError(f"{pattern!r} not in {log} after {timeout:.0f} s")


def measure(name: str, extra: list[str], seconds: float) -> Measured:
    """``tandem up --realtime EXTRA`` for ``seconds`` of wall time after its start."""
    out = Path(tempfile.mkdtemp(prefix="bench-rt-"))
    root = f"rt{uuid.uuid4().hex[:6]}"
    placed = "--placement" in extra
    where = [] if placed else ["--endpoint", f"tcp/127.0.0.1:{free_port()}"]
    log = out / "up.log"
    argv = [sys.executable, "-m", "services.launcher.up", "--realtime", "--root", root]
    argv += [*where, "--out", str(out), "--quiet", *extra]
    with open(log, "wb") as sink:
        proc = subprocess.Popen(argv, stdout=sink, stderr=subprocess.STDOUT)
    try:
        endpoint = _found(r"the launcher's router is at (\S+),", log, 120)
        secrets = None
        if placed:  # secure: the operator's session, with the run's fresh secrets
            secrets = Path(_found(r"CLI: zenoh --config (\S+)", log, 60)).parent
        config = BusConfig(connect=(endpoint,), root=root, secrets=secrets, user=OPERATOR)
        with Bus(config, sender="bench") as bus:
            _found(r"(goal sent)", log, 120)
            start = time.monotonic()
            while time.monotonic() - start < seconds:
                time.sleep(1.0)
            replies = bus.get(bus.keys.status("simulator"))
            status = m.decode(replies[0][1], m.Status)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(180)
    report = analyse(Path(_found(r"MCAP: (\S+)", log, 60)))
    planner = cfg.load_scenario().planner
    reached = report.reached(planner.goal_tolerance_xy, planner.goal_tolerance_yaw)
    return Measured(name, dict(status.counters), reached, report.goal_error_xy)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.bench_realtime", description=__doc__
    )
    parser.add_argument("--minutes", type=float, default=5.0)
    parser.add_argument("--quick", action="store_true", help="30 s")
    parser.add_argument("--placement", type=Path, help="also run on this placement (root)")
    args = parser.parse_args(argv)
    seconds = 30.0 if args.quick else args.minutes * 60
    runs = [measure("one host, loopback", [], seconds)]
    if args.placement:
        runs.append(measure(f"placement {args.placement}", ["--placement", str(args.placement)],
                            seconds))  # fmt: skip
    print(machine_summary())
    print(f"real-time mode, default scenario, {seconds:.0f} s of wall time per run")
    for run in runs:
        print("\n".join(run.lines()))
    if len(runs) == 2:
        base, placed = runs
        print(
            f"placement / loopback: p50 ×{placed.p50_ms / base.p50_ms:.2f},"
            f" p99 ×{placed.p99_ms / base.p99_ms:.2f}"
        )
    print(json.dumps({run.name: run.counters for run in runs}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
