"""Whole deployment, lockstep: simulated seconds per wall second, vs the in-process composition.

``python -m benchmarks.bench_deployment [--ticks N] [--rounds R] [--quick]``

- **deployment**: ``tandem up`` on the default scenario (router + recorder + planner + MPC +
  two agents + simulator, each its own process, the recorder writing MCAP) — the rate is
  measured from ``sim/truth`` ticks seen by a subscriber, between the first tick and tick N.
- **in-process**: :class:`common.loop.Composition` — the same world,
  agents, MPC and planner called in one process, same scenario, same N ticks.

The two are run in ``--rounds`` alternating rounds (default 3) and the medians are
compared: this machine's speed drifts between runs, the composition's alone by up to ±25 %.

The ratio deployment / in-process is what the bus and the process split cost. Between the
same two ticks the benchmark also reads each process's CPU time per thread (Linux ``/proc``)
and prints it per tick — Python threads, zenoh's receive threads (which run the handlers),
its send and other threads — against the budget a rate implies (cores × T / rate).
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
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
from common.keys import OPERATOR
from common.loop import Composition
from common.net import free_port
from common.security.layout import Secrets


def in_process(scenario: cfg.Scenario, ticks: int) -> float:
    """Simulated s per wall s of the composition."""
    comp = Composition(scenario)
    g = scenario.world.goal
    assert g is not None
    comp.send_goal((g.x, g.y, g.yaw))
    t0 = time.perf_counter()
    comp.run(ticks)
    return ticks * scenario.model.T / (time.perf_counter() - t0)


def _thread_group(comm: str) -> str:
    """What a thread is, from its name: zenoh names its runtime threads (``rx-0``, ``tx-0``,
    ``acc-0``, ``app-0``, ...); Python threads keep the program's name."""
    kind = comm.rstrip("0123456789").rstrip("-")
    if kind == "rx":
        return "zenoh rx"  # receive + the Python handlers run on it (decoding included)
    if kind == "tx":
        return "zenoh tx"
    if kind in ("python", "python3", "tandem"):
        return "Python"
    return "zenoh other"


def _cpu_seconds(root_pid: int) -> dict[tuple[str, str], float]:
    """CPU time (user + system, s) of ``root_pid`` and its descendants, by process name (the
    module after ``-m``) and thread group (:func:`_thread_group`), from Linux ``/proc``."""
    parent: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    parent[int(entry)] = int(f.read().rsplit(")", 1)[1].split()[1])
            except OSError:
                continue
    tick_hz = os.sysconf("SC_CLK_TCK")
    out: dict[tuple[str, str], float] = {}
    todo = [root_pid]
    while todo:
        pid = todo.pop()
        todo += [child for child, ppid in parent.items() if ppid == pid]
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                argv = f.read().decode().split("\0")
            tasks = os.listdir(f"/proc/{pid}/task")
        except OSError:
            continue
        name = argv[argv.index("-m") + 1] if "-m" in argv else os.path.basename(argv[0])
        if "--robot" in argv:
            name += f" {argv[argv.index('--robot') + 1]}"
        for task in tasks:
            try:
                with open(f"/proc/{pid}/task/{task}/stat") as f:
                    stat = f.read()
            except OSError:
                continue
            comm = stat[stat.index("(") + 1 : stat.rindex(")")]
            fields = stat.rsplit(")", 1)[1].split()
            key = (name, _thread_group(comm))
            out[key] = out.get(key, 0.0) + (int(fields[11]) + int(fields[12])) / tick_hz
    return out


def deployment(
    ticks: int, secrets: Secrets | None = None
) -> tuple[float, float, dict[tuple[str, str], float]]:
    """Simulated s per wall s of ``tandem up``, its start-up time (s) and the CPU time per
    tick of each of its processes (s), between the first tick and tick N; secure (``tandem up
    --secrets``, read as the operator) with ``secrets``."""
    port = free_port()
    endpoint = f"{'tls' if secrets else 'tcp'}/127.0.0.1:{port}"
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
            *(["--secrets", str(secrets.root)] if secrets else []),
        ],
        stdout=open(os.path.join(out, "up.log"), "wb"),  # noqa: SIM115 — the process owns it
        stderr=subprocess.STDOUT,
        env={**os.environ},
    )
    seen: dict[int, float] = {}
    cpu: dict[int, dict[tuple[str, str], float]] = {}
    done = threading.Event()

    def on_truth(_key: str, truth: m.Truth) -> None:
        tick = truth.header.tick
        if tick in (1, ticks):
            seen[tick] = time.perf_counter()
            cpu[tick] = _cpu_seconds(proc.pid)
        if tick >= ticks:
            done.set()

    try:
        deadline = time.monotonic() + 60
        bus = None
        while bus is None and time.monotonic() < deadline:
            try:
                config = BusConfig(
                    connect=(endpoint,),
                    root=root,
                    secrets=secrets.root if secrets else None,
                    user=OPERATOR,
                )
                bus = Bus(config, sender="bench")
            except Exception:
                time.sleep(0.3)
        assert bus is not None, "router did not come up"
        with bus:
            bus.subscribe(bus.keys.truth, m.Truth, on_truth, lambda *a: None)
            deadline = time.monotonic() + ticks / 60 * 20 + 120
            while not done.wait(timeout=1.0):
                if proc.poll() is not None or time.monotonic() > deadline:
                    with open(os.path.join(out, "up.log"), errors="replace") as f:
                        tail = f.read()[-3000:]
                    raise RuntimeError(f"deployment reached only {len(seen)} marks:\n{tail}")
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(120)
    rate = (ticks - 1) / 60.0 / (seen[ticks] - seen[1])
    per_tick = {
        name: (cpu[ticks][name] - cpu[1].get(name, 0.0)) / (ticks - 1) for name in cpu[ticks]
    }
    return rate, seen[1] - t_launch, per_tick


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.bench_deployment", description=__doc__
    )
    parser.add_argument("--ticks", type=int, default=1800, help="ticks to measure (60 per sim s)")
    parser.add_argument("--quick", action="store_true", help="600 ticks, one round")
    parser.add_argument(
        "--rounds", type=int, default=3, help="alternating deployment/composition runs (median)"
    )
    args = parser.parse_args(argv)
    ticks = 600 if args.quick else args.ticks
    rounds = 1 if args.quick else max(1, args.rounds)
    scenario = cfg.load_scenario()
    # Alternate the two and take medians: this machine's speed drifts by ±15 % between runs.
    runs = []
    for _ in range(rounds):
        rate, startup, cpu = deployment(ticks)
        runs.append((rate, startup, cpu, in_process(scenario, ticks)))
    bus_rate = statistics.median(r[0] for r in runs)
    local_rate = statistics.median(r[3] for r in runs)
    _, startup, cpu, _ = min(runs, key=lambda r: abs(r[0] - bus_rate))  # the median run's
    T = scenario.model.T
    print(machine_summary())
    print(
        f"default scenario, lockstep, {ticks} ticks ({ticks / 60:.0f} s of sim time), "
        f"median of {rounds} alternating rounds"
    )
    print(
        f"  deployment (7 processes + router, recorded): {bus_rate:6.2f} sim s / wall s"
        f"  (start-up {startup:.1f} s; rounds: {', '.join(f'{r[0]:.2f}' for r in runs)})"
    )
    print(
        f"  in-process composition (no bus):            {local_rate:6.2f} sim s / wall s"
        f"  (rounds: {', '.join(f'{r[3]:.2f}' for r in runs)})"
    )
    print(f"  ratio deployment / in-process: {bus_rate / local_rate:.2f}")
    cores = os.cpu_count() or 1
    print(f"  CPU per tick of each process (the median deployment round, {cores} cores), ms:")
    groups = ("Python", "zenoh rx", "zenoh tx", "zenoh other")
    print(f"    {'process':24s} {'all':>6s} " + " ".join(f"{g:>11s}" for g in groups))
    for name in sorted({n for n, _ in cpu}, key=lambda n: -sum(cpu.get((n, g), 0) for g in groups)):
        parts = [cpu.get((name, g), 0.0) * 1e3 for g in groups]
        print(f"    {name:24s} {sum(parts):6.2f} " + " ".join(f"{v:11.2f}" for v in parts))
    total = sum(cpu.values())
    print(
        f"    {'total':24s} {total * 1e3:6.2f}  -> at most {cores * T / total:.1f} sim s / "
        f"wall s on {cores} cores even with perfect overlap"
    )
    print(f"  CPU budget per tick at 5x real time on {cores} cores: {cores * T / 5 * 1e3:.2f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
