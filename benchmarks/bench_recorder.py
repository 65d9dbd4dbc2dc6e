"""Recorder benchmark: highest sustained msg/s with zero loss, vs a bare mcap writer.

``python -m benchmarks.bench_recorder [--quick]``

A real router and a real recorder process (``--rerun none``); publisher processes
(:mod:`benchmarks.bus_load`) offer rising rates, a few seconds each, on one key per step.
A step passes when the MCAP holds every message sent, in order, with a loss count of 0.
The peer, in the same run: :class:`mcap.writer.Writer` writing the very same payloads
(zstd, same chunk size) in-process, flat out — the floor no recorder of ours can beat.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mcap.writer import CompressionType, Writer

from benchmarks.machine import machine_summary
from common.net import free_port, wait_port
from services.recorder.reading import read_run


def bare_writer_rate(payloads: list[bytes]) -> float:
    """msg/s of mcap's own writer on the same payloads (one channel, zstd)."""
    with tempfile.TemporaryDirectory() as tmp, open(Path(tmp) / "bare.mcap", "wb") as f:
        t0 = time.perf_counter()
        writer = Writer(f, compression=CompressionType.ZSTD)
        writer.start()
        schema = writer.register_schema("tandem.ComCmd", "jsonschema", b"{}")
        channel = writer.register_channel("bench", "json", schema)
        for i, data in enumerate(payloads):
            writer.add_message(channel, time.time_ns(), data, i, i)
        writer.finish()
        return len(payloads) / (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.bench_recorder", description=__doc__
    )
    parser.add_argument("--quick", action="store_true", help="fewer, shorter steps")
    parser.add_argument("--seconds", type=float, default=3.0, help="duration of each step")
    args = parser.parse_args(argv)
    rates = [2000, 5000] if args.quick else [2000, 4000, 8000, 12000, 16000]
    seconds = 1.5 if args.quick else args.seconds
    publishers = 2  # each a process, so the offered load is not one Python loop's limit

    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    env = {**os.environ, "TANDEM_ZENOH_CONNECT": endpoint, "TANDEM_ROOT": "bench"}
    out = Path(tempfile.mkdtemp(prefix="bench-recorder-"))
    router = subprocess.Popen(
        [sys.executable, "-m", "common.router", "--listen", endpoint],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    recorder = None
    steps = []
    try:
        wait_port(port)
        recorder = subprocess.Popen(
            [sys.executable, "-m", "services.recorder", "--out", str(out)],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        time.sleep(2.0)
        for step, rate in enumerate(rates):
            per_pub = int(rate / publishers)
            count = int(per_pub * seconds)
            procs = [
                subprocess.Popen(
                    [
                        sys.executable,
                        "-m",
                        "benchmarks.bus_load",
                        "--key",
                        f"bench/robot/{p + 1}/com_cmd_s{step}",
                        "--count",
                        str(count),
                        "--rate",
                        str(per_pub),
                        "--sender",
                        f"pub{p}",
                        "--linger",
                        "1.0",
                    ],
                    env=env,
                    stdout=subprocess.PIPE,
                    text=True,
                )
                for p in range(publishers)
            ]
            achieved = sum(
                float(proc.communicate(timeout=300)[0].split(" at ")[1].split()[0])
                for proc in procs
            )
            steps.append((step, rate, count * publishers, achieved))
        time.sleep(1.0)
    finally:
        if recorder is not None:
            recorder.send_signal(signal.SIGINT)
            recorder.wait(60)
        router.terminate()
        router.wait()

    run_file = next(out.glob("*.mcap"))
    messages, contents = read_run(run_file)
    print(machine_summary())
    print(f"recorder, {publishers} publisher processes, {seconds:.1f} s per step")
    best = 0.0
    payloads: list[bytes] = []
    for step, rate, sent, achieved in steps:
        got = [x for x in messages if x.key.endswith(f"_s{step}")]
        payloads += [x.payload for x in got]
        in_order = all(
            [json.loads(x.payload)["header"]["seq"] for x in got if x.key == key]
            == sorted(json.loads(x.payload)["header"]["seq"] for x in got if x.key == key)
            for key in {x.key for x in got}
        )
        ok = len(got) == sent and in_order
        lost = sum(
            int(v)
            for k, v in contents.metadata["loss"].items()
            if k.endswith(f"_s{step}#pub0") or k.endswith(f"_s{step}#pub1")
        )
        print(
            f"  offered {rate:6d} msg/s (achieved {achieved:8.0f}): "
            f"recorded {len(got):6d}/{sent:6d}"
            f"  lost {lost}  {'ok' if ok and lost == 0 else 'LOSS'}"
        )
        if ok and lost == 0:
            best = max(best, achieved)
    bare = bare_writer_rate(payloads)
    print(f"  highest sustained zero-loss rate: {best:.0f} msg/s")
    print(f"  bare mcap writer, same {len(payloads)} payloads: {bare:.0f} msg/s")
    print(f"  ratio recorder/bare writer: {best / bare:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
