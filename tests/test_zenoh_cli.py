"""The README's zenoh CLI commands against a real deployment (``tandem up``, lockstep).

Each command is the real ``zenoh`` executable (zenoh-cli) talking to the deployment's router,
exactly as a person types it; its effect is checked on the bus.
"""

from __future__ import annotations

import json
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from common import messages as m
from tests.conftest import ZENOH_CLI, wait_for
from tests.deployment import Launched

SERVICES = ("recorder", "planner", "central_mpc", "robot_agent.1", "robot_agent.2", "simulator")


class Deployment(Launched):
    """``tandem up --no-goal``, waiting for goals from the CLI."""

    def __init__(self, tmp: Path) -> None:
        super().__init__(tmp, ["--no-goal"], prefix="cli")

    def wait_up(self) -> None:
        bus = self.connect()
        for i in (1, 2):
            self.keep(bus.keys.state(i), m.RobotState)
        self.keep(bus.keys.truth, m.Truth)
        self.keep(bus.keys.planner_path, m.Path)

        def all_up() -> bool:
            if self.proc.poll() is not None:
                raise AssertionError(self.log())
            alive = bus.alive(f"{self.root}/alive/**", timeout=0.5)
            return all(any(a.endswith(f"/{s}") for a in alive) for s in SERVICES)

        wait_for(all_up, timeout=90, interval=0.5, what="all services alive")
        wait_for(lambda: self.latest(self.key("sim/truth")) is not None, timeout=30, what="ticking")


@pytest.fixture(scope="module")
def deployment(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Deployment]:
    d = Deployment(tmp_path_factory.mktemp("cli"))
    try:
        d.wait_up()
        yield d
    finally:
        d.close()


def test_read_a_service_status_with_the_cli(deployment: Deployment) -> None:
    out = deployment.zenoh("get", "-s", deployment.key("simulator/status"), "--decoder", "json")
    status = json.loads(out.stdout.strip().splitlines()[-1])
    assert status["service"] == "simulator"
    assert status["tick"] > 0


def test_read_a_service_parameters_with_the_cli(deployment: Deployment) -> None:
    out = deployment.zenoh("get", "-s", deployment.key("central_mpc/params"), "--decoder", "json")
    params = json.loads(out.stdout.strip().splitlines()[-1])
    assert params["values"]["mpc"]["horizon_s"] == 1.2
    assert "mpc.Q_d" in params["writable"]


def test_change_a_parameter_with_the_cli(deployment: Deployment) -> None:
    deployment.zenoh(
        "put",
        "-k",
        deployment.key("central_mpc/params"),
        "-v",
        '{"name": "mpc.Q_d", "value": 0.001}',
    )

    def changed() -> bool:
        out = deployment.zenoh(
            "get", "-s", deployment.key("central_mpc/params"), "--decoder", "json"
        )
        return json.loads(out.stdout.strip().splitlines()[-1])["values"]["mpc"]["Q_d"] == 0.001

    wait_for(changed, timeout=15, interval=0.5, what="Q_d = 0.001")


def test_subscribe_to_a_robot_state_with_the_cli(deployment: Deployment) -> None:
    proc = subprocess.Popen(
        [
            ZENOH_CLI,
            "--mode",
            "client",
            "--connect",
            deployment.endpoint,
            "subscribe",
            "-k",
            deployment.key("robot/1/state"),
            "--decoder",
            "json",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stdout.readline()  # type: ignore[union-attr]  # one JSON document a line
    finally:
        proc.terminate()
        proc.wait(10)
    state = json.loads(line)
    assert state["robot"] == 1 and state["header"]["sender"] == "robot_agent.1"


def test_send_a_goal_stop_and_resume_with_the_cli(deployment: Deployment) -> None:
    deployment.zenoh(
        "put", "-k", deployment.key("cmd/goal"), "-v", '{"x": 1.3, "y": 0.7, "yaw": 0.0}'
    )
    wait_for(
        lambda: deployment.latest(deployment.key("planner/path")) is not None,
        timeout=30,
        what="the planned path",
    )
    path = deployment.latest(deployment.key("planner/path"))
    assert isinstance(path, m.Path)
    assert abs(path.poses[-1][0] - 1.3) < 0.03

    def walking(expected: bool) -> bool:
        states = [deployment.latest(deployment.key(f"robot/{i}/state")) for i in (1, 2)]
        return all(isinstance(s, m.RobotState) and s.walking is expected for s in states)

    wait_for(lambda: walking(True), timeout=60, what="both robots walking")
    deployment.zenoh("put", "-k", deployment.key("cmd/stop"), "-v", '{"reason": "test"}')
    wait_for(lambda: walking(False), timeout=60, what="both robots stopped")
    state = deployment.latest(deployment.key("robot/1/state"))
    assert isinstance(state, m.RobotState) and "stop" in state.reason
    deployment.zenoh("put", "-k", deployment.key("cmd/resume"), "-v", "{}")
    wait_for(lambda: walking(True), timeout=60, what="walking again")


def test_change_the_payload_with_the_cli(deployment: Deployment) -> None:
    deployment.zenoh("put", "-k", deployment.key("cmd/sim/payload"), "-v", '{"mass": 1.13}')

    def payload() -> float:
        truth = deployment.latest(deployment.key("sim/truth"))
        return truth.payload if isinstance(truth, m.Truth) else -1.0

    wait_for(lambda: abs(payload() - 1.13) < 1e-9, timeout=30, what="payload 1.13 kg")


def test_inject_a_slip_with_the_cli(deployment: Deployment) -> None:
    def com2_x() -> float:
        truth = deployment.latest(deployment.key("sim/truth"))
        assert isinstance(truth, m.Truth)
        return truth.robots[1].com[0]

    before = com2_x()
    deployment.zenoh("put", "-k", deployment.key("cmd/sim/slip"), "-v", '{"robot": 2, "dx": 0.02}')
    out = deployment.zenoh("get", "-s", deployment.key("simulator/status"), "--decoder", "json")
    wait_for(
        lambda: (
            json.loads(
                deployment.zenoh(
                    "get", "-s", deployment.key("simulator/status"), "--decoder", "json"
                )
                .stdout.strip()
                .splitlines()[-1]
            )["counters"].get("fault.SlipCmd")
            == 1
        ),
        timeout=30,
        interval=0.5,
        what="the slip applied",
    )
    del out
    assert com2_x() != before


def test_a_malformed_cli_command_is_answered_on_the_error_key(deployment: Deployment) -> None:
    errors: list[m.Error] = []
    deployment.bus.subscribe(
        deployment.key("simulator/error"), m.Error, lambda _k, e: errors.append(e), lambda *a: None
    )
    time.sleep(0.3)
    deployment.zenoh("put", "-k", deployment.key("cmd/sim/slip"), "-v", '{"robot": 3, "dx": 0.02}')
    wait_for(lambda: errors, timeout=15, what="the error")
    assert errors[0].key == deployment.key("cmd/sim/slip")
    assert "robot" in errors[0].reason
