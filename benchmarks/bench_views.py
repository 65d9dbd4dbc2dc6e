"""Recorder views benchmark: what the Foxglove and ROS 2 channels cost the recorder.

``python -m benchmarks.bench_views RUN.mcap``

The JSON messages of a recorded run go through :class:`~services.recorder.mcap_run.RunWriter`
flat out, as the recorder's writer thread writes them, four times: JSON only (the peer),
with the Foxglove channels (the default), with the ROS 2 channels (``--ros2``), with both.
Printed per configuration: µs of writer time per tick (one ``sim/clock``), the share of one
core that is at the run's own pace (60 ticks per sim second) and the file's size.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.machine import machine_summary
from common import config as cfg
from common.keys import Keys
from services.recorder.foxglove import FoxgloveChannels
from services.recorder.mcap_run import RunWriter
from services.recorder.reading import iter_run
from services.recorder.ros2 import Ros2Channels


def write(messages: list, keys: Keys, extras: tuple, out: Path) -> tuple[float, int]:
    """Writer seconds for ``messages`` and the file's bytes."""
    out.mkdir()
    writer = RunWriter(out / "run", keys, extras=extras)
    t0 = time.perf_counter()
    for msg in messages:
        writer.write(msg.key, msg.payload, msg.publish_time_ns)
    writer.close()
    return time.perf_counter() - t0, writer.path.stat().st_size


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_views", description=__doc__)
    parser.add_argument("run", type=Path, help="a recorded run (its JSON channels are used)")
    args = parser.parse_args(argv)
    messages = [x for x in iter_run(args.run) if not x.key.startswith("/")]
    root = messages[0].key.split("/", 1)[0]
    keys = Keys(root)
    ticks = sum(1 for x in messages if x.key == keys.clock)
    scenario = cfg.load_scenario()
    print(machine_summary())
    print(f"run: {args.run.name}, {len(messages)} JSON messages, {ticks} ticks")
    configs = {
        "json only": lambda: (),
        "+ foxglove": lambda: (FoxgloveChannels(keys, scenario),),
        "+ ros2": lambda: (Ros2Channels(keys, scenario),),
        "+ both": lambda: (FoxgloveChannels(keys, scenario), Ros2Channels(keys, scenario)),
    }
    base = None
    for name, extras in configs.items():
        with tempfile.TemporaryDirectory() as tmp:
            seconds, size = min(
                write(messages, keys, extras(), Path(tmp) / str(k)) for k in range(2)
            )
        per_tick = seconds / max(ticks, 1) * 1e6
        base = base or per_tick
        print(
            f"  {name:11s} {per_tick:7.0f} µs/tick  {per_tick * 60 / 1e6:6.1%} of a core at "
            f"60 ticks/s  file {size / 2**20:6.1f} MiB  ×{per_tick / base:.2f} of JSON only"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
