"""Cost of the input limits: the bus's decode path (size and nesting checks, then the schema)
against the schema's decode alone, on one default run's messages and on refused payloads.

``python -m benchmarks.bench_fuzz [--ticks N] [--quick]``

- **Valid messages**: one default run (the in-process composition, goal sent at tick 0)
  gives each tick's messages as receivers get them: the clock (read by the planner, both
  agents and the MPC), each robot's sensors (its agent), state (the MPC, the partner, the
  planner), CoM and arm commands (the simulator), and the truth and MPC plan (the recorder).
  Both paths decode all of them; the payloads per second of each and their ratio are
  printed.
- **Share of a tick**: what the checks add per tick (the checks alone over one tick's
  decodes) against the CPU time of the tick itself (:meth:`Composition.tick`: the
  simulator, both agents and the MPC, measured in the same run). Target: under 2 %.
- **Refused payloads**: truncated, 1,000-deep, 5 MB, huge string, extra field, another
  message type: payloads per second of each path (the bus path refuses the size and the
  nesting before parsing).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import time
from collections.abc import Callable

import numpy as np

from benchmarks.machine import machine_summary
from common import bus
from common import messages as m
from common.config import load_scenario
from common.loop import Composition
from common.robot_model import ARM_JOINTS

READERS = {"Clock": 4, "Sensors": 1, "RobotState": 3, "ComCmd": 1, "ArmCmd": 1}
"""How many services decode each message of a tick (docs/architecture.md, the table)."""


def _sensors(robot: int, tick: int) -> m.Sensors:
    joints = dict.fromkeys(ARM_JOINTS, 0.0123456789)
    return m.Sensors(
        header=m.header(tick / 60.0, tick, "simulator", tick),
        robot=robot,
        joint_positions=joints,
        motor_position_errors=joints,
        imu_acc=[0.01, -0.02, 9.81],
        imu_gyro=[0.001, 0.002, 0.003],
        odometry=[0.8123456789, 0.7123456789, 0.0012345678],
        foot_forces={"left": 25.123456, "right": 24.987654},
        com_reference=[0.8123456789, 0.7123456789],
        rest_delta_xc=0.0123456789,
    )


def run_ticks(ticks: int) -> tuple[list[tuple[type[m.Message], bytes]], list[float]]:
    """One default run: every (type, payload) a receiver decodes, and each tick's CPU s."""
    sc = load_scenario()
    comp = Composition(sc)
    goal = sc.world.goal
    assert goal is not None
    comp.send_goal((goal.x, goal.y, goal.yaw))
    decoded: list[tuple[type[m.Message], bytes]] = []
    cpu: list[float] = []
    for k in range(ticks):
        t0 = time.process_time()
        rec = comp.tick()
        cpu.append(time.process_time() - t0)
        hdr = m.header(rec.truth.header.stamp, k, "simulator", k)
        clock = m.Clock(header=hdr, mode="lockstep")
        batch: list[m.Message] = [clock] * READERS["Clock"]
        for i in (1, 2):
            batch.append(_sensors(i, k))
            if i in rec.states:
                batch += [rec.states[i]] * READERS["RobotState"]
        if rec.control.commands is not None:
            batch += [c.to_message(hdr) for c in rec.control.commands]
        batch += [
            m.ArmCmd(header=hdr, robot=i, joint_targets=dict.fromkeys(ARM_JOINTS, 0.1))
            for i in (1, 2)
        ]
        batch.append(rec.truth)
        if rec.plan is not None:
            batch.append(rec.plan)
        decoded += [(type(msg), m.encode(msg)) for msg in batch]
    return decoded, cpu


def refused(valid: bytes) -> dict[str, tuple[type[m.Message], bytes]]:
    """One payload of each refused class, built from a valid state."""
    doc = json.loads(valid)
    other = m.encode(m.Stop(reason="user"))
    return {
        "truncated": (m.RobotState, valid[: len(valid) // 2]),
        "1,000-deep": (m.ParamSet, b'{"name": "a", "value": ' + b"[" * 1000 + b"]" * 1000 + b"}"),
        "5 MB": (m.Stop, json.dumps({"reason": "x" * 5_000_000}).encode()),
        "huge string": (m.Stop, json.dumps({"reason": "x" * 200_000}).encode()),
        "extra field": (m.RobotState, json.dumps({**doc, "extra": 1}).encode()),
        "another type": (m.RobotState, other),
    }


def _pass_s(decode: Callable, payloads: list[tuple[type[m.Message], bytes]]) -> float:
    """Seconds of one pass of ``decode`` over ``payloads``."""
    t0 = time.perf_counter()
    for kind, payload in payloads:
        with contextlib.suppress(m.DecodeError):
            decode(payload, kind)
    return time.perf_counter() - t0


def _check(payload: bytes, _kind: type[m.Message]) -> None:
    bus.check_payload(payload)


PATHS: dict[str, Callable] = {
    "bus.decode": bus.decode,
    "messages.decode": m.decode,
    "checks": _check,
}
"""The validation path, the schema's decode alone (the peer), and the checks alone."""


def rates(payloads: list[tuple[type[m.Message], bytes]], repeat: int) -> dict[str, float]:
    """Payloads per second of each of :data:`PATHS`: the best of ``repeat`` passes, the
    paths' passes interleaved so that a shared machine's load falls on all alike."""
    best = dict.fromkeys(PATHS, float("inf"))
    for _ in range(repeat):
        for name, decode in PATHS.items():
            best[name] = min(best[name], _pass_s(decode, payloads))
    return {name: len(payloads) / s for name, s in best.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--ticks", type=int, default=600, help="ticks of the default run")
    ap.add_argument("--quick", action="store_true", help="120 ticks, fewer passes")
    args = ap.parse_args(argv)
    ticks = 120 if args.quick else args.ticks
    repeat = 3 if args.quick else 7
    payloads, cpu = run_ticks(ticks)
    print(machine_summary())
    print(f"default run: {ticks} ticks, {len(payloads)} decodes ({len(payloads) / ticks:.0f}/tick)")
    r = rates(payloads, repeat)
    print(
        f"valid   bus.decode {r['bus.decode']:10.0f}/s  messages.decode "
        f"{r['messages.decode']:10.0f}/s  checks alone {r['checks']:10.0f}/s"
    )
    print(
        f"ratio bus.decode/messages.decode (valid, payloads/s): "
        f"{r['bus.decode'] / r['messages.decode']:.3f}"
    )
    added_s = len(payloads) / ticks / r["checks"]
    tick_cpu = float(np.median(cpu))
    print(
        f"checks add {added_s * 1e6:.1f} us per tick; a tick's CPU (composition, p50) "
        f"{tick_cpu * 1e6:.0f} us: share {added_s / tick_cpu * 100:.2f} % (target < 2 %)"
    )
    state = next(p for k, p in payloads if k is m.RobotState)
    for name, (kind, payload) in refused(state).items():
        one = [(kind, payload)] * (3 if len(payload) > 1_000_000 else 200)
        r = rates(one, repeat)
        a, b = r["bus.decode"], r["messages.decode"]
        print(
            f"refused {name:13s} bus.decode {a:10.0f}/s  messages.decode {b:10.0f}/s  "
            f"ratio {a / b:8.2f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
