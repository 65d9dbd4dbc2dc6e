"""Security's cost: one-hop latency and deployment speed with mutual TLS + passwords + access
control against the same without, measured in the same run.

``python -m benchmarks.bench_security [--count N] [--ticks N] [--rounds R] [--quick]``

- **latency**: two routers (``common.router``) on free loopback ports, one plain (``tcp/``),
  one secure (``tls/``, passwords, the access control generated from ``common/keys.py``, the
  refusal log on), and a third secure one without the refusal log (``--no-refusal-log``: what
  reading zenoh's trace log costs). Through each, the MPC's user publishes ``robot/1/com_cmd`` with
  :class:`common.bus.TypedPublisher` and the simulator's user receives it with
  :meth:`common.bus.Bus.subscribe`, one message at a time (latency, not throughput), in
  alternating rounds; p50 and p99 of each.
- **deployment**: ``tandem up`` on the default scenario in lockstep, plain and ``--secrets``
  in alternating rounds (:func:`benchmarks.bench_deployment.deployment`); median sim s per
  wall s of each.

Ratios: plain latency / secure latency, secure speed / plain speed (1 = free; target ≥ 0.9);
for the speed also the median of each round's pair (plain and secure run back to back), which
a shared machine's drift between rounds disturbs less.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from benchmarks.bench_bus import _sample_msg
from benchmarks.bench_deployment import deployment
from benchmarks.machine import machine_summary
from common import messages as m
from common.bus import Bus, BusConfig
from common.net import free_port, wait_port
from common.security.certs import generate
from common.security.layout import Secrets

ROOT = "bench"


def _router(endpoint: str, secrets: Secrets | None, *extra: str) -> subprocess.Popen:
    args = ["--secrets", str(secrets.root), *extra] if secrets else []
    proc = subprocess.Popen(
        [sys.executable, "-m", "common.router", "--listen", endpoint, *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "TANDEM_ROOT": ROOT},
    )
    wait_port(int(endpoint.rsplit(":", 1)[1]))
    return proc


def latency(endpoint: str, secrets: Secrets | None, count: int) -> np.ndarray:
    """Latencies (s) of ``count`` one-at-a-time ``com_cmd`` messages, MPC → simulator."""

    def config(user: str) -> BusConfig:
        return BusConfig(
            connect=(endpoint,), root=ROOT, secrets=secrets.root if secrets else None, user=user
        )

    arrived = threading.Event()
    with (
        Bus(config("central_mpc"), sender="central_mpc") as pub_bus,
        Bus(config("simulator"), sender="simulator") as sub_bus,
    ):
        key = pub_bus.keys.com_cmd(1)
        sub_bus.subscribe(key, m.ComCmd, lambda _k, _msg: arrived.set(), lambda *a: None)
        pub = pub_bus.publisher(key, m.ComCmd)
        time.sleep(1.0)  # the subscription reaches the publisher through the router
        lat = np.empty(count)
        for i in range(-50, count):  # 50 warm-up messages
            arrived.clear()
            t0 = time.perf_counter()
            pub.put(_sample_msg(pub.header(max(i, 0) * 0.0167, max(i, 0))))
            if not arrived.wait(2.0):
                raise RuntimeError(f"message {i} lost (secure={secrets is not None})")
            if i >= 0:
                lat[i] = time.perf_counter() - t0
    return lat


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tandem bench security", description=__doc__)
    parser.add_argument("--count", type=int, default=4000, help="latency messages per kind")
    parser.add_argument("--ticks", type=int, default=1800, help="deployment ticks per round")
    parser.add_argument("--rounds", type=int, default=3, help="alternating deployment rounds")
    parser.add_argument("--quick", action="store_true", help="1000 messages, 600 ticks, 1 round")
    args = parser.parse_args(argv)
    count, ticks, rounds = (1000, 600, 1) if args.quick else (args.count, args.ticks, args.rounds)
    folder = Path(tempfile.mkdtemp(prefix="bench-secrets-"))
    secrets = generate(folder / "s")
    plain_ep, secure_ep = f"tcp/127.0.0.1:{free_port()}", f"tls/127.0.0.1:{free_port()}"
    quiet_ep = f"tls/127.0.0.1:{free_port()}"
    routers = [
        _router(plain_ep, None),
        _router(secure_ep, secrets),
        _router(quiet_ep, secrets, "--no-refusal-log"),
    ]
    kinds = {
        "plain": (plain_ep, None),
        "secure": (secure_ep, secrets),
        "no-log": (quiet_ep, secrets),
    }
    lat: dict[str, list[np.ndarray]] = {name: [] for name in kinds}
    try:
        for _ in range(4):  # interleaved: all share whatever else the machine does
            for name, (endpoint, folder) in kinds.items():
                lat[name].append(latency(endpoint, folder, count // 4))
    finally:
        for proc in routers:
            proc.terminate()
            proc.wait()
    speed: dict[str, list[float]] = {"plain": [], "secure": []}
    for _ in range(rounds):
        speed["plain"].append(deployment(ticks)[0])
        speed["secure"].append(deployment(ticks, secrets)[0])
    print(machine_summary())
    print(f"one-hop latency through the router (com_cmd, MPC → simulator), {count} messages each")
    p = {}
    for name, runs in lat.items():
        us = np.concatenate(runs) * 1e6
        p[name] = (float(np.percentile(us, 50)), float(np.percentile(us, 99)))
        label = {"no-log": "secure, refusal log off"}.get(name, name)
        print(f"  {label:24s}  p50 {p[name][0]:7.1f} us  p99 {p[name][1]:7.1f} us")
    print(
        f"  ratio plain/secure: p50 {p['plain'][0] / p['secure'][0]:.2f}  "
        f"p99 {p['plain'][1] / p['secure'][1]:.2f}  (refusal log off: p50 "
        f"{p['plain'][0] / p['no-log'][0]:.2f}  p99 {p['plain'][1] / p['no-log'][1]:.2f})"
    )
    print(f"deployment, default scenario, lockstep, {ticks} ticks, median of {rounds} rounds")
    med = {name: statistics.median(r) for name, r in speed.items()}
    for name, runs in speed.items():
        rounds_text = ", ".join(f"{r:.2f}" for r in runs)
        print(f"  {name:6s}  {med[name]:6.2f} sim s / wall s  (rounds: {rounds_text})")
    paired = [s / p for s, p in zip(speed["secure"], speed["plain"], strict=True)]
    print(
        f"  ratio secure/plain: {med['secure'] / med['plain']:.2f} of the medians; "
        f"median of the rounds' pairs {statistics.median(paired):.2f} "
        f"({', '.join(f'{r:.2f}' for r in paired)})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
