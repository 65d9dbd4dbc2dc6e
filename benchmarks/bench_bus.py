"""Bus benchmark: one-hop latency through the router, ours vs raw zenoh-python.

``python -m benchmarks.bench_bus [--count N] [--quick]``

Starts a real router (``common.router``) on a free loopback port; one client session publishes
and another subscribes, both through the router (one hop each way through it, as between two
services). Each round trip of the measurement is a single 200-byte-class message whose send
time is read from the wall clock of the same process, so no clock sync is involved:

- **tandem**: :class:`common.bus.TypedPublisher` (header, msgspec JSON encode) →
  :meth:`common.bus.Bus.subscribe` (strict decode + validation) → callback;
- **raw**: ``session.put(bytes)`` → raw subscriber callback, the same bytes.

Messages are sent one at a time (the next after the previous arrived), so the figure is
latency, not throughput. Prints p50/p99 for both and the ratio.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import threading
import time

import numpy as np

from benchmarks.machine import machine_summary
from common import messages as m
from common.bus import CONGESTION, Bus, BusConfig
from common.net import free_port


def _sample_msg(header: m.Header) -> m.ComCmd:
    return m.ComCmd(
        header=header,
        robot=1,
        com=[1.2345678901234, 0.5678901234567],
        com_vel=[0.0212345678901, 0.0012345678901],
        com_acc=[0.0, 0.0],
        yaw=0.0,
    )


def measure(endpoint: str, count: int, typed: bool) -> tuple[np.ndarray, int]:
    """Latencies (s) of ``count`` one-at-a-time messages, and the payload size (bytes)."""
    config = BusConfig(connect=(endpoint,), root="bench")
    arrived = threading.Event()
    with Bus(config, sender="bench-pub") as pub_bus, Bus(config, sender="bench-sub") as sub_bus:
        key = "bench/robot/1/com_cmd"
        if typed:
            sub_bus.subscribe(key, m.ComCmd, lambda _k, _msg: arrived.set(), lambda *a: None)
            pub = pub_bus.publisher(key, m.ComCmd)
        else:
            sub_bus.subscribe_raw(key, lambda _s: arrived.set())
            raw_pub = pub_bus.session.declare_publisher(key, congestion_control=CONGESTION)
            raw = m.encode(_sample_msg(m.Header(stamp=0.0, tick=0, sender="bench-pub", seq=0)))
        time.sleep(1.0)  # let the subscription reach the publisher through the router
        lat = np.empty(count)
        for i in range(-50, count):  # 50 warm-up messages
            arrived.clear()
            t0 = time.perf_counter()
            if typed:
                msg = _sample_msg(pub.header(max(i, 0) * 0.0167, max(i, 0)))
                pub.put(msg)
            else:
                raw_pub.put(raw)
            if not arrived.wait(2.0):
                raise RuntimeError(f"message {i} lost in the latency benchmark (typed={typed})")
            if i >= 0:
                lat[i] = time.perf_counter() - t0
        size = len(m.encode(_sample_msg(pub.header(0.0, 0)))) if typed else len(raw)
    return lat, size


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_bus", description=__doc__)
    parser.add_argument("--count", type=int, default=5000)
    parser.add_argument("--quick", action="store_true", help="500 messages")
    args = parser.parse_args(argv)
    count = 500 if args.quick else args.count
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    router = subprocess.Popen(
        [sys.executable, "-m", "common.router", "--listen", endpoint],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        time.sleep(1.5)
        results = {}
        # Interleave the two to share whatever else the machine is doing.
        for typed in (False, True, False, True):
            lat, size = measure(endpoint, count // 2, typed)
            name = "tandem" if typed else "raw"
            results.setdefault(name, []).append(lat)
            results[name + "_size"] = size
    finally:
        router.terminate()
        router.wait()
    print(machine_summary())
    print(f"one-hop latency through the router, {count} messages each, one at a time")
    p = {}
    for name in ("raw", "tandem"):
        lat = np.concatenate(results[name]) * 1e6
        p[name] = (np.percentile(lat, 50), np.percentile(lat, 99))
        print(
            f"  {name:7s} payload {results[name + '_size']:4d} B  "
            f"p50 {p[name][0]:7.1f} us  p99 {p[name][1]:7.1f} us"
        )
    print(
        f"  ratio tandem/raw: p50 {p['tandem'][0] / p['raw'][0]:.2f}x  "
        f"p99 {p['tandem'][1] / p['raw'][1]:.2f}x"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
