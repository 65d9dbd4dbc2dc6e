"""``tandem up`` supervising its services: restarts, a bounded stop, logs that outlive it.

Real processes on a real router on 127.0.0.1. The walks to the goal are slow (minutes).
"""

from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path

import pytest

from common import config as cfg
from common import messages as m
from common.net import port_open
from services.launcher.supervision import STOP_BUDGET_S
from services.recorder.analysis import analyse
from tests.conftest import wait_for
from tests.deployment import Launched, assert_transport_ok
from tests.test_launcher import _running, _wait_up

SERVICES = (
    "router",
    "recorder",
    "planner",
    "central_mpc",
    "robot_agent.1",
    "robot_agent.2",
    "simulator",
)


def _wait_ticks(run: Launched) -> None:
    wait_for(
        lambda: re.search(r"tick [1-9]", run.log()) is not None or run.proc.poll() is not None,
        timeout=120,
        what="the first ticks",
    )
    assert run.proc.poll() is None, run.log()[-3000:]


def test_ctrl_c_ends_the_run_within_the_stop_budget_even_when_services_hang(
    tmp_path: Path,
) -> None:
    """Four stopped (SIGSTOP) services and the recorder: one shared deadline, not 30 s each."""
    run = Launched(tmp_path, ["--no-goal", "--progress-every", "0.2"], prefix="hang")
    try:
        _wait_up(run)
        _wait_ticks(run)
        hung = ["simulator", "central_mpc", "robot_agent.1", "robot_agent.2", "recorder"]
        for name in hung:
            os.kill(run.pid_of(name), signal.SIGSTOP)
        started = time.monotonic()
        run.proc.send_signal(signal.SIGINT)
        run.proc.wait(STOP_BUDGET_S + 60)
        took = time.monotonic() - started
    finally:
        run.close()
    log = run.log()
    assert took <= STOP_BUDGET_S + 10, f"the stop took {took:.0f} s\n{log[-3000:]}"
    for name in hung:
        assert f"{name} did not stop in time: killing it" in log, log[-3000:]
        assert not _running(run.pid_of(name))


def test_the_services_last_lines_are_in_the_run_log_after_kill_9_of_the_launcher(
    tmp_path: Path,
) -> None:
    run = Launched(tmp_path, ["--no-goal", "--progress-every", "0.2"], prefix="logs")
    try:
        _wait_up(run)
        _wait_ticks(run)
        pids = [run.pid_of(name) for name in SERVICES]
        run.proc.kill()
        run.proc.wait(10)
        port = int(run.endpoint.rsplit(":", 1)[1])
        wait_for(
            lambda: not any(_running(pid) for pid in pids) and not port_open(port),
            timeout=60,
            interval=0.2,
            what="every service to stop",
        )
    finally:
        run.close()
    (log_file,) = run.out.glob("run-*.log")
    text = log_file.read_text()
    for name in SERVICES:
        last = "router stopped" if name == "router" else "service stopped"
        assert re.search(rf"service={re.escape(name)} msg=\"?{last}", text), (name, text[-3000:])
    assert "service=launcher" in text, "the launcher's own lines are missing"


def test_a_killed_recorder_is_restarted_into_a_new_mcap_and_the_run_goes_on(
    tmp_path: Path,
) -> None:
    run = Launched(tmp_path, ["--no-goal", "--progress-every", "0.2"], prefix="rec")
    try:
        _wait_up(run)
        _wait_ticks(run)
        os.kill(run.pid_of("recorder"), signal.SIGKILL)
        wait_for(
            lambda: "recorder restarted" in run.log() or run.proc.poll() is not None,
            timeout=60,
            what="the recorder restarted",
        )
        wait_for(lambda: len(list(run.out.glob("*.mcap"))) == 2, timeout=60, what="a new MCAP")
        wait_for(lambda: "restarts recorder=1" in run.log(), timeout=30, what="the progress line")
        restarted_at = _last_tick(run)
        wait_for(  # 1 s of sim time for the new recorder to record
            lambda: _last_tick(run) >= restarted_at + 60, timeout=120, what="ticks recorded"
        )
        assert run.proc.poll() is None, run.log()[-3000:]
        run.proc.send_signal(signal.SIGINT)
        status = run.wait(120)
    finally:
        run.close()
    log = run.log()
    assert status == 0, log[-3000:]
    assert "restarts: recorder=1" in log, log[-3000:]
    assert analyse(run.mcap()).ticks > 0


@pytest.mark.slow
def test_a_planner_killed_mid_walk_is_restarted_and_the_pair_reaches_the_goal(
    tmp_path: Path,
) -> None:
    run = Launched(tmp_path, ["--exit-on-goal", "--timeout", "900"], prefix="plan")
    try:
        bus = run.connect()
        run.keep(bus.keys.truth, m.Truth)
        wait_for(lambda: _sim_time(run) >= 5.0, timeout=300, interval=0.2, what="5 s of walk")
        os.kill(run.pid_of("planner"), signal.SIGKILL)
        status = run.wait(900)
    finally:
        run.close()
    log = run.log()
    assert status == 0, log[-3000:]
    assert "planner restarted" in log and "restarts: planner=1" in log, log[-3000:]
    assert_transport_ok(analyse(run.mcap()), cfg.load_scenario())


@pytest.mark.slow
def test_an_agent_killed_mid_walk_and_restarted_gets_the_plan_and_the_pair_reaches_the_goal(
    tmp_path: Path,
) -> None:
    """``--restart robot_agent.2``: the fresh agent knows no plan; the planner plans the last
    goal again from where the pair stands, without a new goal from anyone."""
    args = ["--exit-on-goal", "--timeout", "900", "--restart", "robot_agent.2"]
    run = Launched(tmp_path, args, prefix="agent")
    try:
        bus = run.connect()
        run.keep(bus.keys.truth, m.Truth)
        wait_for(lambda: _sim_time(run) >= 10.0, timeout=300, interval=0.2, what="10 s of walk")
        os.kill(run.pid_of("robot_agent.2"), signal.SIGKILL)
        status = run.wait(900)
    finally:
        run.close()
    log = run.log()
    assert status == 0, log[-3000:]
    assert "robot_agent.2 restarted" in log and "restarts: robot_agent.2=1" in log, log[-3000:]
    (run_log,) = run.out.glob("run-*.log")
    assert "planning the last goal again" in run_log.read_text()
    assert_transport_ok(analyse(run.mcap()), cfg.load_scenario())


@pytest.mark.slow
def test_lockstep_holds_while_the_router_is_gone_and_the_pair_walks_on_to_the_goal(
    tmp_path: Path,
) -> None:
    """The router killed mid-walk and restarted by the launcher: the simulator advances no
    sim time while its producers are unreachable, and the pair reaches the goal."""
    run = Launched(tmp_path, ["--exit-on-goal", "--timeout", "900"], prefix="bus")
    try:
        bus = run.connect()
        run.keep(bus.keys.truth, m.Truth)
        wait_for(lambda: _sim_time(run) >= 5.0, timeout=300, interval=0.2, what="5 s of walk")
        os.kill(run.pid_of("router"), signal.SIGKILL)
        killed_at = time.monotonic()
        before = _sim_time(run)
        wait_for(
            lambda: "router restarted" in run.log() or run.proc.poll() is not None,
            timeout=60,
            what="the router restarted",
        )
        wait_for(lambda: _sim_time(run) != before, timeout=120, interval=0.005, what="ticks")
        after, gone_for = _sim_time(run), time.monotonic() - killed_at
        status = run.wait(900)
    finally:
        run.close()
    log = run.log()
    assert gone_for >= 0.5, gone_for
    assert after - before <= 0.1, f"{after - before:.2f} s of sim time in {gone_for:.1f} s"
    assert "router unreachable: holding" in log and "router back: resuming" in log, log[-3000:]
    assert status == 0, log[-3000:]
    report = analyse(run.mcap())
    assert_transport_ok(report, cfg.load_scenario())


def _last_tick(run: Launched) -> int:
    """The tick of the launcher's latest progress line."""
    ticks = re.findall(r"  tick (\d+)", run.log())
    return int(ticks[-1]) if ticks else -1


def _sim_time(run: Launched) -> float:
    truth = run.latest(run.key("sim/truth"))
    return -1.0 if truth is None else truth.header.stamp
