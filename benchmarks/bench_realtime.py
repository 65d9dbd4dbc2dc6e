"""Real-time mode: tick latency (sensors published → all commands received) and deadline misses.

``python -m benchmarks.bench_realtime [--minutes 5] [--quick]``

Runs ``tandem up --realtime`` on the default scenario (walking to its goal) for the given
wall time and reads the simulator's status: its latency percentiles (µs) over every tick
whose commands all arrived, and how many ticks missed their 1/60 s deadline. The peer is
the deadline itself: the ratio p99 / T says how much of the budget the loop uses.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
import time
import uuid

from benchmarks.machine import machine_summary
from common import messages as m
from common.bus import Bus, BusConfig
from common.net import free_port


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.bench_realtime", description=__doc__
    )
    parser.add_argument("--minutes", type=float, default=5.0)
    parser.add_argument("--quick", action="store_true", help="30 s")
    args = parser.parse_args(argv)
    seconds = 30.0 if args.quick else args.minutes * 60
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    root = f"rt{uuid.uuid4().hex[:6]}"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "services.launcher.up",
            "--realtime",
            "--endpoint",
            endpoint,
            "--root",
            root,
            "--out",
            tempfile.mkdtemp(prefix="bench-rt-"),
            "--quiet",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        time.sleep(5.0)
        with Bus(BusConfig(connect=(endpoint,), root=root), sender="bench") as bus:
            start = time.monotonic()
            while time.monotonic() - start < seconds:
                time.sleep(1.0)
            replies = bus.get(bus.keys.status("simulator"))
            status = m.decode(replies[0][1], m.Status)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(120)
    c = status.counters
    T_us = 1e6 / 60
    print(machine_summary())
    print(
        f"real-time mode, default scenario, {seconds:.0f} s of wall time, {c.get('ticks', 0)} ticks"
    )
    print(
        f"  tick latency p50 {c.get('latency_p50_us', 0) / 1000:.2f} ms  "
        f"p99 {c.get('latency_p99_us', 0) / 1000:.2f} ms  (deadline {T_us / 1000:.2f} ms)"
    )
    print(f"  deadline misses {c.get('deadline_misses', 0)} of {c.get('ticks', 0)} ticks")
    print(f"  p99 / deadline: {c.get('latency_p99_us', 0) / T_us:.2f}")
    print(json.dumps(c))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
