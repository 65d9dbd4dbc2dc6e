"""The launcher's child processes: start one, stream its output, signal it, wait for it.

Each service runs in its own session (Ctrl-C at the terminal reaches the launcher only, which
then stops the services in order) and dies with the launcher: the kernel sends it SIGTERM when
the launcher exits, even by SIGKILL (``prctl(PR_SET_PDEATHSIG)``), and each service stops on
SIGTERM as on Ctrl-C.

:func:`stop_stage` stops a group at once: each member gets the signal together and the
group waits on one shared deadline, so stragglers never add their waits up.
"""

from __future__ import annotations

import collections
import contextlib
import ctypes
import functools
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from common.logs import Logger
from services.launcher.restarts import RestartPolicy

COLOURS = {
    "router": "37",
    "recorder": "35",
    "planner": "36",
    "central_mpc": "33",
    "robot_agent.1": "34",
    "robot_agent.2": "32",
    "simulator": "31",
    "launcher": "1",
}
"""ANSI colour of each process's log prefix."""
WIDTH = max(len(name) for name in COLOURS)
PR_SET_PDEATHSIG = 1  # prctl(2)
_prctl = ctypes.CDLL(None, use_errno=True).prctl if sys.platform.startswith("linux") else None


def _stop_with(launcher_pid: int) -> None:
    """Run in each child between fork and exec: the kernel sends it SIGTERM when the
    launcher dies (prctl PR_SET_PDEATHSIG), or now if it died before this ran."""
    if _prctl is not None:
        _prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != launcher_pid:
            os.kill(os.getpid(), signal.SIGTERM)


class Console:
    """Prefixed, coloured lines from every process (colour only on a terminal)."""

    def __init__(self, log_file: Path | None = None) -> None:
        self.colour = sys.stdout.isatty() and os.environ.get("NO_COLOR") is None
        self.log_path = log_file
        self._lock = threading.Lock()
        self._logfmt = Logger("launcher")  # formats the launcher's lines for the file
        self._fd = (
            os.open(log_file, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644) if log_file else -1
        )

    def line(self, name: str, text: str) -> None:
        prefix = f"[{name.ljust(WIDTH)}]"
        if self.colour:
            prefix = f"\033[{COLOURS.get(name, '0')}m{prefix}\033[0m"
        with self._lock:
            print(f"{prefix} {text}", flush=True)

    def own(self, text: str) -> None:
        """A line of the launcher's own: on the console and in the run's log file."""
        self.line("launcher", text)
        if self._fd >= 0:
            with contextlib.suppress(OSError):
                os.write(self._fd, (self._logfmt.format("info", text) + "\n").encode())


@dataclass
class Child:
    """One service process: its name, command line, and the last 30 lines it printed."""

    name: str
    argv: list[str]
    env: dict[str, str] = field(default_factory=dict)
    """Its own environment, over the run's."""
    policy: RestartPolicy = field(default_factory=lambda: RestartPolicy(restart=False))
    popen: subprocess.Popen | None = None
    tail: collections.deque[str] = field(default_factory=lambda: collections.deque(maxlen=30))
    stopping: bool = False
    """Asked to stop: its exit is no failure."""
    restarts: int = 0
    """Times it was started again after dying."""
    restart_at: float | None = None
    """``time.monotonic()`` at which it is started again (None: no restart due)."""

    def start(self, env: dict[str, str], on_line: Callable[[Child, str], None]) -> None:
        """Start the process; a daemon thread passes each line it prints to ``on_line``."""
        self.popen = subprocess.Popen(
            self.argv,
            env={**env, **self.env},
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            start_new_session=True,  # Ctrl-C reaches the launcher, not them
            preexec_fn=functools.partial(_stop_with, os.getpid()),
        )
        threading.Thread(target=self._pump, args=(on_line,), daemon=True).start()

    def _pump(self, on_line: Callable[[Child, str], None]) -> None:
        assert self.popen is not None and self.popen.stdout is not None
        for raw in self.popen.stdout:
            text = raw.rstrip("\n")
            self.tail.append(text)
            on_line(self, text)

    def died(self) -> bool:
        """It exited without being asked to (and no restart of it is pending)."""
        return (
            self.popen is not None
            and self.popen.poll() is not None
            and not self.stopping
            and self.restart_at is None
        )

    def running(self) -> bool:
        return self.popen is not None and self.popen.poll() is None

    def signal(self, sig: int) -> None:
        """Send ``sig`` if it still runs; from now on its exit is expected."""
        self.stopping = True
        if self.popen is not None and self.popen.poll() is None:
            self.popen.send_signal(sig)

    def kill(self, say: Callable[[str], None], why: str) -> None:
        """SIGKILL it if it still runs, saying ``why``."""
        if self.running():
            assert self.popen is not None
            say(f"{self.name} {why}: killing it")
            self.popen.kill()
            self.popen.wait()


def stop_stage(
    stage: Sequence[Child], wait_s: float, deadline: float, say: Callable[[str], None]
) -> None:
    """SIGINT to every child of ``stage`` at once, then wait for all of them together, up to
    ``wait_s`` wall seconds and never past ``deadline`` (``time.monotonic()``); the ones
    still running then are SIGKILLed only at ``deadline``, so they keep stopping while later
    stages do."""
    for child in stage:
        child.signal(signal.SIGINT)
    end = min(time.monotonic() + wait_s, deadline)
    while any(child.running() for child in stage) and time.monotonic() < end:
        time.sleep(0.05)
    if time.monotonic() >= deadline:
        for child in stage:
            child.kill(say, "did not stop in time")


class ChildDied(RuntimeError):
    """A service exited while the run was on."""

    def __init__(self, child: Child) -> None:
        assert child.popen is not None
        super().__init__(f"{child.name} exited with status {child.popen.returncode}")
        self.child = child
