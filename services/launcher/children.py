"""The launcher's child processes: start one, stream its output, signal it, wait for it.

Each service runs in its own session (Ctrl-C at the terminal reaches the launcher only, which
then stops the services in order) and dies with the launcher: the kernel sends it SIGTERM when
the launcher exits, even by SIGKILL (``prctl(PR_SET_PDEATHSIG)``), and each service stops on
SIGTERM as on Ctrl-C.
"""

from __future__ import annotations

import collections
import ctypes
import functools
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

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

    def __init__(self) -> None:
        self.colour = sys.stdout.isatty() and os.environ.get("NO_COLOR") is None
        self._lock = threading.Lock()

    def line(self, name: str, text: str) -> None:
        prefix = f"[{name.ljust(WIDTH)}]"
        if self.colour:
            prefix = f"\033[{COLOURS.get(name, '0')}m{prefix}\033[0m"
        with self._lock:
            print(f"{prefix} {text}", flush=True)


@dataclass
class Child:
    """One service process: its name, command line, and the last 30 lines it printed."""

    name: str
    argv: list[str]
    popen: subprocess.Popen | None = None
    tail: collections.deque[str] = field(default_factory=lambda: collections.deque(maxlen=30))
    stopping: bool = False
    """Asked to stop: its exit is no failure."""

    def start(self, env: dict[str, str], on_line: Callable[[Child, str], None]) -> None:
        """Start the process; a daemon thread passes each line it prints to ``on_line``."""
        self.popen = subprocess.Popen(
            self.argv,
            env=env,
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
        """It exited without being asked to."""
        return self.popen is not None and self.popen.poll() is not None and not self.stopping

    def signal(self, sig: int) -> None:
        """Send ``sig`` if it still runs; from now on its exit is expected."""
        self.stopping = True
        if self.popen is not None and self.popen.poll() is None:
            self.popen.send_signal(sig)

    def wait(self, timeout: float, say: Callable[[str], None]) -> None:
        """Wait up to ``timeout`` s for it to exit, then SIGKILL it (saying so)."""
        if self.popen is None:
            return
        try:
            self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            say(f"{self.name} did not stop in {timeout:.0f} s: killing it")
            self.popen.kill()
            self.popen.wait()


class ChildDied(RuntimeError):
    """A service exited while the run was on."""

    def __init__(self, child: Child) -> None:
        assert child.popen is not None
        super().__init__(f"{child.name} exited with status {child.popen.returncode}")
        self.child = child
