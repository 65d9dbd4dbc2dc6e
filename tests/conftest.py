"""Shared fixtures for the integration tests: a real Zenoh router and real service processes.

Each test module that needs the bus gets its own router on a free loopback port and its own
key root, so tests never hear each other.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from common.net import free_port, port_open

ROOT = Path(__file__).resolve().parent.parent
PYTHON = sys.executable
ZENOH_CLI = str(Path(sys.executable).with_name("zenoh"))


@dataclass
class Proc:
    """A service process whose output goes to a log file."""

    name: str
    popen: subprocess.Popen
    log_path: Path

    def log(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def alive(self) -> bool:
        return self.popen.poll() is None

    def stop(self, timeout: float = 20.0) -> int:
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGINT)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait()
        return self.popen.returncode

    def kill9(self) -> None:
        self.popen.kill()
        self.popen.wait()


@dataclass
class BusEnv:
    """A running router and the environment that points services at it."""

    endpoint: str
    root: str
    tmp: Path
    env: dict[str, str]
    procs: list[Proc] = field(default_factory=list)

    def spawn(self, name: str, *args: str, extra_env: dict[str, str] | None = None) -> Proc:
        log_path = self.tmp / f"{name}.log"
        log_file = open(log_path, "wb")  # noqa: SIM115 — owned by the process
        popen = subprocess.Popen(
            [PYTHON, *args],
            cwd=ROOT,
            env={**self.env, **(extra_env or {})},
            stdout=log_file,
            stderr=subprocess.STDOUT,
        )
        proc = Proc(name, popen, log_path)
        self.procs.append(proc)
        return proc

    def zenoh(self, *args: str, timeout: float = 20.0) -> subprocess.CompletedProcess:
        """Run the real ``zenoh`` CLI (zenoh-cli) against the test router."""
        return subprocess.run(
            [ZENOH_CLI, "--mode", "client", "--connect", self.endpoint, *args],
            capture_output=True,
            text=True,
            timeout=timeout,
            env=self.env,
        )

    def bus(self, sender: str = "test"):
        from common.bus import Bus, BusConfig

        return Bus(BusConfig(connect=(self.endpoint,), root=self.root), sender=sender)


def wait_for(predicate, timeout: float = 20.0, interval: float = 0.05, what: str = "") -> None:
    """Poll ``predicate`` until true; fail with ``what`` after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout} s waiting for {what or predicate}")


def start_router(tmp: Path) -> tuple[BusEnv, Proc]:
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    root = f"t{uuid.uuid4().hex[:8]}"
    env = {
        **os.environ,
        "TANDEM_ZENOH_CONNECT": endpoint,
        "TANDEM_ROOT": root,
        "PYTHONUNBUFFERED": "1",
    }
    bus_env = BusEnv(endpoint, root, tmp, env)
    router = bus_env.spawn("router", "-m", "common.router", "--listen", endpoint)
    wait_for(lambda: port_open(port) or not router.alive(), timeout=15, what="the router to listen")
    assert router.alive(), router.log()
    return bus_env, router


@pytest.fixture(scope="module")
def bus_env(tmp_path_factory: pytest.TempPathFactory) -> Iterator[BusEnv]:
    tmp = tmp_path_factory.mktemp("bus")
    env, _router = start_router(tmp)
    yield env
    for proc in reversed(env.procs):
        proc.stop()
