"""Input limits on a real deployment (``tandem up`` on a real router): each poison input is
answered on the receiving service's ``…/error`` key, and every process runs on.

One deployment serves the module; each test sends one kind of input and checks the answer,
then that the services still tick (docs/architecture.md, "Input limits").
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterator

import pytest

from common import messages as m
from common.bus import MAX_DEPTH
from common.keys import SERVICES
from tests import answers
from tests.answers import ErrorLog
from tests.conftest import wait_for
from tests.deployment import Launched


@pytest.fixture(scope="module")
def deployment(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Launched, ErrorLog]]:
    run = Launched(tmp_path_factory.mktemp("limits"), ["--no-goal"], prefix="lim")
    try:
        bus = run.connect()
        errors = ErrorLog(bus)
        wait_for(
            lambda: (
                status_of(run, "simulator") is not None and status_of(run, "simulator").tick > 0
            ),  # type: ignore[union-attr]
            timeout=180,
            what="the deployment to tick",
        )
        for i in (1, 2):
            run.keep(bus.keys.state(i), m.RobotState)
        yield run, errors
        assert run.proc.poll() is None, run.log()[-3000:]
    finally:
        run.close()


def status_of(run: Launched, service: str) -> m.Status | None:
    assert run.bus is not None
    return answers.status_of(run.bus, service)


def assert_ticking(run: Launched, *services: str) -> None:
    assert run.bus is not None
    answers.assert_ticking(run.bus, *services)
    assert run.proc.poll() is None, run.log()[-3000:]


def put(run: Launched, key: str, payload: bytes) -> None:
    assert run.bus is not None
    run.bus.session.put(key, payload)


def wait_errors(errors: ErrorLog, start: int, key: str, services: set[str]) -> list[m.Error]:
    return errors.wait(start, key, services)


def test_a_q_d_of_1e308_gets_an_error_reply_and_the_mpc_keeps_ticking(deployment) -> None:
    run, errors = deployment
    key = run.key("central_mpc/params")
    start = errors.mark()
    put(run, key, json.dumps({"name": "mpc.Q_d", "value": 1e308}).encode())
    (err,) = wait_errors(errors, start, key, {"central_mpc"})
    assert "set mpc.Q_d" in err.reason and "<= 10000.0" in err.reason, err.reason
    assert_ticking(run, "central_mpc")
    params = run.bus.get(key)  # type: ignore[union-attr]
    assert m.decode(params[0][1], m.Params).values["mpc"]["Q_d"] == 0.0


def test_a_kp1_of_minus_1e308_is_refused_by_each_agent(deployment) -> None:
    run, errors = deployment
    start = errors.mark()
    for i in (1, 2):
        put(run, run.key(f"robot_agent.{i}/params"), b'{"name": "arm.Kp1", "value": -1e308}')
    for i in (1, 2):
        (err,) = wait_errors(
            errors, start, run.key(f"robot_agent.{i}/params"), {f"robot_agent.{i}"}
        )
        assert "set arm.Kp1" in err.reason and ">= 0.0" in err.reason, err.reason
    assert_ticking(run, "robot_agent.1", "robot_agent.2")


def test_a_param_set_nested_1000_deep_gets_an_error_reply_from_every_service(
    deployment,
) -> None:
    run, errors = deployment
    start = errors.mark()
    deep = b'{"name": "mpc.Q_d", "value": ' + b"[" * 1000 + b"]" * 1000 + b"}"
    for service in SERVICES:
        put(run, run.key(f"{service}/params"), deep)
    for service in SERVICES:
        (err,) = wait_errors(errors, start, run.key(f"{service}/params"), {service})
        assert f"nested 1001 deep exceeds the limit of {MAX_DEPTH}" in err.reason, err.reason
    assert_ticking(run, "simulator", "central_mpc")
    assert all(status_of(run, s) is not None for s in SERVICES)


def test_a_goal_yaw_of_1e308_is_refused_and_nothing_is_planned(deployment) -> None:
    run, errors = deployment
    key = run.key("cmd/goal")
    start = errors.mark()
    put(run, key, b'{"x": 1.2, "y": 0.7, "yaw": 1e308}')
    (err,) = wait_errors(errors, start, key, {"planner"})
    assert "$.yaw" in err.reason, err.reason
    status = status_of(run, "planner")
    assert status is not None and status.counters.get("plans", 0) == 0


def test_a_goal_yaw_beyond_pi_is_planned_wrapped(deployment) -> None:
    run, _errors = deployment
    replies = run.bus.get(run.key("planner/plan?x=1.2;y=0.7;yaw=6.3"), timeout=60.0)  # type: ignore[union-attr]
    assert replies and replies[0][2], replies
    path = m.decode(replies[0][1], m.Path)
    assert path.goal.yaw == pytest.approx(6.3 - 2 * math.pi)


def _com_cmd(tick: int) -> bytes:
    header = {"stamp": 0.0, "tick": tick, "sender": "test", "seq": 0}
    doc = {"header": header, "robot": 1, "com": [0.0, 0.0], "com_vel": [0.0, 0.0]}
    return json.dumps({**doc, "com_acc": [0.0, 0.0], "yaw": 0.0}).encode()


@pytest.mark.parametrize(("tick", "says"), [(10**15, "$.header.tick"), (10**8, "ahead of")])
def test_a_command_of_a_far_tick_is_refused_by_the_simulator_not_taken_as_a_reset(
    deployment, tick: int, says: str
) -> None:
    run, errors = deployment
    key = run.key("robot/1/com_cmd")
    start = errors.mark()
    put(run, key, _com_cmd(tick))
    (err,) = wait_errors(errors, start, key, {"simulator"})
    assert says in err.reason, err.reason
    assert_ticking(run, "simulator", "central_mpc")  # on from its tick: no reset


def test_a_2048_character_stop_reason_leaves_the_agents_states_accepted(deployment) -> None:
    run, errors = deployment
    start = errors.mark()
    sent_at = status_of(run, "simulator").tick  # type: ignore[union-attr]
    put(run, run.key("cmd/stop"), json.dumps({"reason": "s" * 2048}).encode())
    time.sleep(1.0)
    for i in (1, 2):
        wait_for(
            lambda i=i: (
                (s := run.latest(run.key(f"robot/{i}/state"))) is not None
                and s.header.tick > sent_at + 10
            ),  # type: ignore[attr-defined]
            timeout=30,
            what=f"robot {i}'s states, decoded, after the stop",
        )
    refused = [e for e in errors.since(start) if "RobotState" in e.reason]
    assert not refused, refused[:2]
    put(run, run.key("cmd/resume"), b"{}")


def test_every_process_is_alive_after_the_poison_inputs(deployment) -> None:
    run, _errors = deployment
    assert_ticking(run, "simulator", "central_mpc", "robot_agent.1", "robot_agent.2")
    assert all(status_of(run, s) is not None for s in SERVICES), run.log()[-3000:]
    assert run.proc.poll() is None
