"""Replay benchmark: ``tandem replay RUN --rrd`` against Rerun's own ``rerun mcap convert``.

``python -m benchmarks.bench_replay RUN.mcap [--repeat N]``

Both convert the same file to an ``.rrd``, as separate processes, alternately, ``N`` times;
printed: the median wall time and CPU time (user + system of the process and its children)
of each, and the ratio ours / Rerun's (target ≤ 1).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.machine import machine_summary


def timed(cmd: list[str]) -> tuple[float, float]:
    """Wall and CPU seconds of one command (it must succeed)."""
    before = os.times()
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    wall = time.perf_counter() - t0
    after = os.times()
    return wall, (after.children_user - before.children_user) + (
        after.children_system - before.children_system
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_replay", description=__doc__)
    parser.add_argument("run", type=Path)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    rerun = str(Path(sys.executable).with_name("rerun"))
    ours: list[tuple[float, float]] = []
    theirs: list[tuple[float, float]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeat):
            out = Path(tmp) / f"{k}"
            theirs.append(timed([rerun, "mcap", "convert", str(args.run), "-o", f"{out}-r.rrd"]))
            ours.append(
                timed(
                    [
                        sys.executable,
                        "-m",
                        "services.recorder.replay",
                        str(args.run),
                        "--rrd",
                        f"{out}-t.rrd",
                    ]
                )
            )
    print(machine_summary())
    print(
        f"run: {args.run.name}, {args.run.stat().st_size / 2**20:.1f} MiB, {args.repeat} runs each"
    )
    for name, rows in (("tandem replay --rrd", ours), ("rerun mcap convert", theirs)):
        wall = statistics.median(r[0] for r in rows)
        cpu = statistics.median(r[1] for r in rows)
        print(f"  {name:20s} wall {wall:6.2f} s  cpu {cpu:6.2f} s")
    ratio_wall = statistics.median(r[0] for r in ours) / statistics.median(r[0] for r in theirs)
    ratio_cpu = statistics.median(r[1] for r in ours) / statistics.median(r[1] for r in theirs)
    print(f"  ratio ours/rerun: wall {ratio_wall:.2f}, cpu {ratio_cpu:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
