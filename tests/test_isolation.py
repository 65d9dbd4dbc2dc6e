"""Run isolation: a launcher never joins another deployment, a service never doubles one.

A router port in use is refused by ``tandem up`` before it starts anything; a service whose
``<root>/alive/<name>`` token is declared by another process refuses to start, and the
launcher never restarts it.
"""

from __future__ import annotations

import os
import signal
import socket
import time
from pathlib import Path

from common.runtime import EXIT_NAME_IN_USE
from services.launcher.restarts import RestartPolicy, policies
from tests.conftest import start_router, wait_for
from tests.deployment import Launched
from tests.test_launcher import _wait_up


def test_tandem_up_refuses_a_router_port_in_use_before_starting_anything(tmp_path: Path) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        run = Launched(tmp_path, ["--no-goal"], prefix="iso", endpoint=f"tcp/127.0.0.1:{port}")
        try:
            status = run.proc.wait(60)
        finally:
            run.close()
    log = run.log()
    assert status != 0, log[-3000:]
    assert f"tcp/127.0.0.1:{port} is in use" in log, log[-3000:]
    assert "router is up" not in log and " is up (pid" not in log, log[-3000:]
    assert not list(run.out.glob("*.mcap")), "a recorder started"


def test_a_service_whose_name_is_alive_elsewhere_refuses_to_start(tmp_path: Path) -> None:
    env, router = start_router(tmp_path)
    try:
        with env.bus("other-run") as bus:
            bus.declare_token(bus.keys.alive("planner"))
            planner = env.spawn("planner", "-m", "services.planner")
            status = planner.popen.wait(60)
            assert status == EXIT_NAME_IN_USE, planner.log()[-3000:]
            assert "refusing to start" in planner.log(), planner.log()[-3000:]
            assert "service up" not in planner.log()
            # The foreign token is still the only one: the refused service declared none.
            assert set(bus.alive(bus.keys.alive("*"))) == {bus.keys.alive("planner")}
        second = env.spawn("planner", "-m", "services.planner")
        with env.bus() as bus:
            wait_for(
                lambda: bus.alive(bus.keys.alive("planner")) or not second.alive(),
                timeout=60,
                what="the planner up once the name is free",
            )
        assert second.alive(), second.log()[-3000:]
        second.stop()
    finally:
        for proc in reversed(env.procs):
            proc.stop()
        router.stop()


def test_a_service_restarted_at_once_after_kill_9_takes_its_name_back(tmp_path: Path) -> None:
    """A killed process's token lingers until the router sees the connection close; the
    successor waits that out (``NAME_RELEASE_S``) instead of refusing."""
    env, router = start_router(tmp_path)
    try:
        first = env.spawn("planner", "-m", "services.planner")
        with env.bus() as bus:
            key = bus.keys.alive("planner")
            wait_for(lambda: bus.alive(key) or not first.alive(), timeout=60, what="planner up")
            first.kill9()
            started = time.monotonic()
            second = env.spawn("planner2", "-m", "services.planner")
            wait_for(lambda: bus.alive(key) or not second.alive(), timeout=60, what="successor")
        assert second.alive(), second.log()[-3000:]
        assert time.monotonic() - started < 60
    finally:
        for proc in reversed(env.procs):
            proc.stop()
        router.stop()


def test_a_refusal_for_a_name_in_use_is_never_restarted() -> None:
    policy = policies(["router", "planner", "simulator"], None, 5)
    assert policy["planner"].delay(0, EXIT_NAME_IN_USE) is None
    assert policy["planner"].delay(0, -9) == 0.5
    assert policy["simulator"].delay(0, -9) is None
    assert RestartPolicy(True, 3).delay(3, 1) is None


def test_tandem_up_stops_when_a_restarted_service_finds_its_name_taken(tmp_path: Path) -> None:
    """Another run's planner on this router: the restarted planner refuses to start, and
    the launcher does not retry it but stops the run."""
    run = Launched(tmp_path, ["--no-goal"], prefix="taken")
    try:
        _wait_up(run)
        bus = run.connect()
        bus.declare_token(bus.keys.alive("planner"))
        os.kill(run.pid_of("planner"), signal.SIGKILL)
        status = run.proc.wait(120)
    finally:
        run.close()
    log = run.log()
    assert status == 1, log[-3000:]
    assert "planner restarted" in log, log[-3000:]
    assert f"SERVICE DIED: planner exited with status {EXIT_NAME_IN_USE}" in log, log[-3000:]
    assert "refusing to start" in log
