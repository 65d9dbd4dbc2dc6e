"""The ``tandem`` CLI's own tools against a real deployment (``tandem up --no-goal``, lockstep):
``status``, ``topics``, ``echo``, ``send``, ``params``; and how the command fails: a missing
scenario file, an unusable argument, no router, each in one line.

Each command runs as a person runs it, a subprocess (``python -m common.cli …``); what it
prints is checked against the live bus. One deployment serves the module.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from common import messages as m
from common.keys import SERVICES, Keys
from common.net import free_port
from tests.answers import status_of
from tests.conftest import ROOT, wait_for
from tests.deployment import Launched


def tandem(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    """``tandem ARGS`` as a subprocess of this interpreter, in the source tree."""
    return subprocess.run(
        [sys.executable, "-m", "common.cli", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def assert_one_line_error(result: subprocess.CompletedProcess[str], status: int) -> str:
    assert result.returncode == status, (result.stdout, result.stderr)
    assert "Traceback" not in result.stderr, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    return lines[0]


# -- without a deployment --------------------------------------------------------------------


def test_version_is_the_package_version() -> None:
    result = tandem("--version")
    assert result.returncode == 0
    assert result.stdout.strip() == f"tandem {importlib.metadata.version('tandem')}"


@pytest.mark.parametrize(
    "command",
    ["up", *(pytest.param(c, marks=pytest.mark.slow) for c in ("sim", "planner", "mpc", "record"))],
)
def test_a_missing_scenario_file_is_one_line(command: str) -> None:
    line = assert_one_line_error(tandem(command, "--scenario", "nope.toml"), 2)
    assert line.startswith(f"tandem {command}: error: nope.toml"), line


@pytest.mark.slow
def test_an_invalid_scenario_file_is_one_line() -> None:
    line = assert_one_line_error(tandem("sim", "--scenario", "README.md"), 2)
    assert "README.md" in line


def test_no_router_is_one_line() -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    line = assert_one_line_error(tandem("status", "--endpoint", endpoint), 1)
    assert f"no router at {endpoint}" in line


def test_a_service_with_no_router_is_one_line() -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    result = subprocess.run(
        [sys.executable, "-m", "common.cli", "sim"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, "TANDEM_ZENOH_CONNECT": endpoint},
    )
    assert assert_one_line_error(result, 1).startswith("tandem sim: error: no router: ")


def test_a_payload_that_is_not_json_is_one_line() -> None:
    line = assert_one_line_error(tandem("send", "cmd/goal", "{x: 1"), 2)
    assert "not JSON" in line


@pytest.mark.slow
def test_an_unknown_option_is_a_usage_error() -> None:
    result = tandem("topics", "--nope")
    assert result.returncode == 2 and "Traceback" not in result.stderr


# -- against a deployment --------------------------------------------------------------------


class Deployment(Launched):
    """``tandem up --no-goal`` with every service alive and the simulator ticking."""

    def __init__(self, tmp: Path) -> None:
        super().__init__(tmp, ["--no-goal"], prefix="tool")

    def wait_up(self) -> None:
        bus = self.connect()

        def all_up() -> bool:
            if self.proc.poll() is not None:
                raise AssertionError(self.log())
            alive = bus.alive(f"{self.root}/alive/*", timeout=0.5)
            return {a.rsplit("/", 1)[1] for a in alive} >= set(SERVICES)

        wait_for(all_up, timeout=90, interval=0.5, what="all services alive")
        wait_for(
            lambda: (s := status_of(bus, "simulator")) is not None and s.tick > 0,
            timeout=30,
            interval=0.2,
            what="ticking",
        )

    def tandem(self, *args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
        """``tandem ARGS --endpoint … --root …`` on this deployment."""
        return tandem(*args, "--endpoint", self.endpoint, "--root", self.root, timeout=timeout)


@pytest.fixture(scope="module")
def deployment(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Deployment]:
    d = Deployment(tmp_path_factory.mktemp("tools"))
    try:
        d.wait_up()
        yield d
    finally:
        d.close()


def test_status_lists_every_service_running(deployment: Deployment) -> None:
    result = deployment.tandem("status", "--json")
    assert result.returncode == 0, result.stderr
    docs = {d["service"]: d for d in map(json.loads, result.stdout.splitlines())}
    assert set(docs) == set(SERVICES)
    assert all(d["state"] == "running" for d in docs.values()), docs
    assert docs["simulator"]["tick"] > 0


def test_topics_lists_the_live_keys_with_types_rates_and_publishers(
    deployment: Deployment,
) -> None:
    result = deployment.tandem("topics", "--rates", "--for", "2", "--json")
    assert result.returncode == 0, result.stderr
    docs = {d["key"]: d for d in map(json.loads, result.stdout.splitlines())}
    keys = Keys(deployment.root)
    for key, publisher in [
        (keys.state(1), "robot_agent.1"),
        (keys.state(2), "robot_agent.2"),
        (keys.clock, "simulator"),
        (keys.com_cmd(1), "central_mpc"),
    ]:
        assert key in docs, sorted(docs)
        kind = keys.message_type(key)
        assert kind is not None and docs[key]["type"] == kind.__name__
        assert docs[key]["publishers"] == [publisher]
        assert docs[key]["sessions"], docs[key]
    # Lockstep: one clock tick, one state of each robot; the rates agree.
    clock = docs[keys.clock]["rate_hz"]
    assert clock > 5, docs[keys.clock]
    for i in (1, 2):
        assert abs(docs[keys.state(i)]["rate_hz"] - clock) < 0.25 * clock, docs


def test_echo_prints_n_decoded_messages(deployment: Deployment) -> None:
    result = deployment.tandem("echo", "robot/1/state", "--count", "3", "--json", "--timeout", "30")
    assert result.returncode == 0, result.stderr
    states = [m.decode(line.encode(), m.RobotState) for line in result.stdout.splitlines()]
    assert len(states) == 3
    assert all(s.robot == 1 and s.header.sender == "robot_agent.1" for s in states)
    assert [s.header.tick for s in states] == sorted(s.header.tick for s in states)


@pytest.mark.slow
def test_echo_gives_up_after_its_timeout(deployment: Deployment) -> None:
    result = deployment.tandem("echo", "no/such/key", "--count", "1", "--timeout", "0.5")
    assert result.returncode == 1 and result.stdout == ""


def test_params_prints_one_value(deployment: Deployment) -> None:
    result = deployment.tandem("params", "central_mpc", "mpc.horizon_s")
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "mpc.horizon_s = 1.2"


def test_send_a_parameter_is_acknowledged_by_reading_it_back(deployment: Deployment) -> None:
    result = deployment.tandem("send", "central_mpc/params", '{"name": "mpc.Q_d", "value": 0.002}')
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.strip() == "accepted: mpc.Q_d = 0.002 (read back)"
    bus = deployment.bus
    assert bus is not None
    [(_key, payload, ok)] = bus.get(bus.keys.params("central_mpc"), timeout=5)
    assert ok and m.decode(payload, m.Params).values["mpc"]["Q_d"] == 0.002
    # Its value already: the refusal still counts, not a read-back of the old value.
    refused = deployment.tandem(
        "send", "central_mpc/params", '{"name": "mpc.horizon_s", "value": 1.2}'
    )
    assert refused.returncode == 1
    assert refused.stdout.startswith(
        "refused by central_mpc: parameter 'mpc.horizon_s' is not writable"
    )


@pytest.mark.slow
def test_send_a_parameter_its_own_value_says_no_change_shows(deployment: Deployment) -> None:
    args = ("central_mpc/params", '{"name": "mpc.Q_e", "value": 0.5}', "--timeout", "1")
    assert deployment.tandem("send", *args).returncode == 0
    again = deployment.tandem("send", *args)
    assert again.returncode == 0, again.stdout + again.stderr
    assert "taken as accepted (the value was 0.5 already)" in again.stdout


@pytest.mark.slow
def test_send_to_a_key_nobody_takes_is_not_sent(deployment: Deployment) -> None:
    result = deployment.tandem("send", "cmd/nothing", "{}")
    assert result.returncode == 1 and "no service takes" in result.stdout


@pytest.mark.slow
def test_send_a_command_without_an_answer_says_so(deployment: Deployment) -> None:
    result = deployment.tandem("send", "cmd/sim/payload", '{"mass": 0.0}', "--timeout", "1")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "no refusal from simulator within 1 s: taken as accepted" in result.stdout


def test_send_a_bad_goal_prints_the_planners_refusal(deployment: Deployment) -> None:
    result = deployment.tandem("send", "cmd/goal", '{"x": 100, "y": 0, "yaw": 0}')
    assert result.returncode == 1
    assert result.stdout.startswith(
        "refused by planner: goal (100.000, 0.000) m is outside the map"
    )


@pytest.mark.slow
def test_status_and_topics_print_tables(deployment: Deployment) -> None:
    keys = Keys(deployment.root)
    table = deployment.tandem("status")
    assert table.returncode == 0
    assert table.stdout.splitlines()[0].split()[:4] == ["service", "state", "tick", "uptime_s"]
    assert all(
        any(row.split()[:2] == [s, "running"] for row in table.stdout.splitlines())
        for s in SERVICES
    ), table.stdout
    table = deployment.tandem("topics", "--for", "1")
    assert any(
        line.split()[:2] == [keys.state(1), "RobotState"] for line in table.stdout.splitlines()
    )


@pytest.mark.slow
def test_params_of_an_unknown_name_is_one_line(deployment: Deployment) -> None:
    unknown = deployment.tandem("params", "central_mpc", "mpc.nope")
    assert "no parameter 'mpc.nope'" in assert_one_line_error(unknown, 2)


@pytest.mark.slow
def test_send_a_goal_of_the_wrong_schema_prints_the_planners_refusal(
    deployment: Deployment,
) -> None:
    invalid = deployment.tandem("send", "cmd/goal", '{"x": "a"}')
    assert invalid.returncode == 1 and invalid.stdout.startswith("refused by planner: invalid Goal")


def test_send_a_good_goal_is_acknowledged_then_answered_when_reached(
    deployment: Deployment,
) -> None:
    # Last: the robots walk from here on. A short walk: 0.3 m straight ahead of the start.
    result = deployment.tandem(
        "send",
        "cmd/goal",
        '{"x": 1.1, "y": 0.7, "yaw": 0.0}',
        "--timeout",
        "30",
        "--reach-timeout",
        "60",
        timeout=90,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].startswith("accepted: the planner published a path of "), lines
    reached = lines[-1]
    assert reached.startswith("goal reached: ") and "(the agents' estimate)" in reached, lines
    distance = float(reached.split()[2])
    assert distance <= 0.05  # planner.goal_tolerance_xy
    # The launcher prints its own line on the same status, from another process: wait for it.
    line = "goal reached (planner): 1.1, 0.7, 0 within"
    wait_for(lambda: line in deployment.log(), timeout=30, what="the launcher's goal line")
    assert "to goal " in deployment.log(), deployment.log()[-2000:]
