"""The fuzz suite: every key a service validates and every queryable, on a real deployment.

The targets are not listed here. Each service's status names the keys it validates
(``Status.inputs``); each of them must be a key of :class:`~common.keys.Keys` (read off the
class, :func:`tests.malformed.every_key`), and its payloads are generated from its message
type (:func:`tests.malformed.refused_payloads`: random bytes, truncated, wrong types, extra
fields, NaN/Infinity, ±1e308, negative masses, 1,000-deep nesting, empty, 5 MB, a valid
message of another type, huge strings). So a new key or message is fuzzed without a test
written for it. Every payload must be answered on each receiving service's ``…/error`` key
with the schema's reason, every get on a queryable that takes a payload with an error reply,
and no process may exit. The slow version then walks the pair to a goal.
"""

from __future__ import annotations

import collections
import math
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from common import messages as m
from common.bus import Bus
from common.keys import SERVICES
from services.recorder.analysis import analyse
from tests.answers import DECODE_REASONS, ErrorLog, assert_ticking, status_of
from tests.conftest import wait_for
from tests.deployment import Launched
from tests.malformed import every_key, refused_payloads

DEFAULT_PER_KEY = 24
"""Payloads per key in the default suite (every class twice)."""
SLOW_PER_KEY = 200
"""Payloads per key in the slow suite."""
GOAL = (1.1, 0.7, 0.0)
"""A goal 30 cm ahead of the default scenario's start (x, y m; yaw rad)."""


def inputs_of(bus: Bus) -> dict[str, set[str]]:
    """Per key, the services that validate it (from their status)."""
    by_key: dict[str, set[str]] = collections.defaultdict(set)
    for service in SERVICES:
        status = status_of(bus, service)
        assert status is not None, f"{service} does not answer its status"
        for key in status.inputs:
            by_key[key].add(service)
    return by_key


def fuzz(run: Launched, per_key: int) -> dict[str, int]:
    """Send ``per_key`` refused payloads to every input of every service; check each answer.
    Returns the payloads sent per key."""
    bus = run.bus
    assert bus is not None
    errors = ErrorLog(bus)
    time.sleep(0.3)  # the error subscription reaches the router
    by_key = inputs_of(bus)
    known = set(every_key(bus.keys))
    assert set(by_key) <= known, f"inputs outside common/keys.py: {set(by_key) - known}"
    start = errors.mark()
    before = {s: _errors_counted(bus, s) for s in SERVICES}
    sent: dict[str, int] = {}
    failed_gets: list[str] = []
    for n, key in enumerate(sorted(by_key)):
        put_kind, get_kind = bus.keys.message_type(key), bus.keys.request_type(key)
        if put_kind is not None:
            for _cls, payload in refused_payloads(put_kind, per_key, seed=n):
                bus.session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
            sent[key] = per_key
        if get_kind is not None:
            for cls, payload in refused_payloads(get_kind, per_key, seed=n):
                replies = bus.get(key, payload=payload, timeout=10.0)
                if not replies or replies[0][2]:
                    failed_gets.append(f"{cls}: {replies[:1]}")
            sent[key] = sent.get(key, 0) + per_key
    assert not failed_gets, failed_gets[:5]

    # Every payload is answered: each receiving service counts an error per payload (its
    # status), and publishes it. This listener may miss some of the replies on a loaded
    # machine (the error key drops towards a congested receiver, docs/architecture.md);
    # those it gets name the key and a decode refusal, never more than were sent.
    expected = {s: sum(sent[k] for k in sent if s in by_key[k]) for s in SERVICES}
    counted = dict.fromkeys(SERVICES, 0)

    def all_counted() -> bool:
        counted.update({s: _errors_counted(bus, s) - before[s] for s in SERVICES})
        return all(counted[s] >= expected[s] for s in SERVICES)

    try:
        wait_for(all_counted, timeout=120, interval=0.5, what="an error for every payload")
    except AssertionError:
        raise AssertionError(f"errors counted {counted}, payloads sent {expected}") from None
    assert all(counted[s] >= expected[s] for s in SERVICES), (counted, expected)

    def answered(key: str, service: str) -> int:
        return sum(
            1
            for e in errors.since(start, key)
            if e.service == service and e.reason.startswith(DECODE_REASONS)
        )

    heard = {(k, s): answered(k, s) for k in sent for s in by_key[k]}
    assert all(heard[(k, s)] <= sent[k] for k, s in heard), heard
    assert sum(heard.values()) > 0, "no error reply reached this listener"
    assert run.proc.poll() is None, run.log()[-3000:]
    assert_ticking(bus, "simulator", "central_mpc", "robot_agent.1", "robot_agent.2")
    assert all(status_of(bus, s) is not None for s in SERVICES)
    return sent


def _errors_counted(bus: Bus, service: str) -> int:
    status = status_of(bus, service)
    assert status is not None, f"{service} does not answer its status"
    return status.counters.get("errors", 0)


@pytest.fixture
def deployment(tmp_path: Path) -> Iterator[Launched]:
    run = Launched(tmp_path, ["--no-goal"], prefix="fz")
    try:
        bus = run.connect()
        wait_for(
            lambda: (s := status_of(bus, "simulator")) is not None and s.tick > 0,
            timeout=180,
            what="the deployment to tick",
        )
        yield run
        assert run.proc.poll() in (None, 0), run.log()[-3000:]  # running, or stopped cleanly
    finally:
        run.close()


def test_tens_of_refused_payloads_on_every_input_are_each_answered_and_all_run_on(
    deployment: Launched,
) -> None:
    sent = fuzz(deployment, DEFAULT_PER_KEY)
    keys = deployment.bus.keys  # type: ignore[union-attr]
    for key in (keys.goal, keys.stop, keys.sim_cmd("reset"), keys.state(2), keys.planner_plan):
        assert key in sent, sorted(sent)
    assert len(sent) >= 20, sent  # every command, stream and parameter key


@pytest.mark.slow
def test_200_refused_payloads_on_every_input_are_each_answered_and_a_goal_is_reached_after(
    deployment: Launched,
) -> None:
    sent = fuzz(deployment, SLOW_PER_KEY)
    bus = deployment.bus
    assert bus is not None
    deployment.keep(bus.keys.truth, m.Truth)
    bus.put(bus.keys.goal, m.Goal(x=GOAL[0], y=GOAL[1], yaw=GOAL[2]))

    def reached() -> bool:
        truth = deployment.latest(bus.keys.truth)
        if not isinstance(truth, m.Truth):
            return False
        x, y, yaw = truth.table
        return math.hypot(x - GOAL[0], y - GOAL[1]) < 0.05 and abs(yaw - GOAL[2]) < 0.05

    wait_for(reached, timeout=300, interval=0.5, what=f"the table at {GOAL}")
    # The record holds every refused payload (stored as it came) and an honest loss count.
    deployment.close()  # Ctrl-C: the recorder finishes its file with the loss count
    assert deployment.proc.returncode == 0, deployment.log()[-3000:]
    report = analyse(deployment.mcap())
    assert not report.truncated and report.lost is not None
    short = {
        key: report.keys.get(key, 0)
        for key in sent
        if bus.keys.message_type(key) is not None and report.keys.get(key, 0) < SLOW_PER_KEY
    }
    assert not short, f"fewer recorded than sent ({SLOW_PER_KEY} each): {short}"
