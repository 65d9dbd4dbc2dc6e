"""SIGINT/SIGTERM stop a process at once, whichever thread gets them, and within a bound."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time

from common.stopping import EXIT_STOP_OVERDUE
from tests.conftest import ROOT

PRELUDE = """
import signal, sys, threading, time
from common.logs import get_logger
from common.stopping import StopSignals
stop = threading.Event()
signals = StopSignals(stop, get_logger("probe"), deadline_s=float(sys.argv[1]))
signals.install()
"""


def _start(body: str, deadline_s: float) -> subprocess.Popen[str]:
    script = PRELUDE + textwrap.dedent(body)
    proc = subprocess.Popen(
        [sys.executable, "-c", script, str(deadline_s)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    assert proc.stdout is not None
    assert proc.stdout.readline().strip() == "ready"
    return proc


def test_a_signal_on_another_thread_sets_the_stop_at_once() -> None:
    """The kernel may hand SIGTERM to any thread; the main thread's wait ends anyway."""
    proc = _start(
        """
        worker = threading.Thread(target=time.sleep, args=(60,), daemon=True)
        worker.start()
        print("ready", flush=True)
        time.sleep(0.2)
        signal.pthread_kill(worker.ident, signal.SIGTERM)
        t0 = time.monotonic()
        assert stop.wait(30)
        print(f"stopped after {time.monotonic() - t0:.3f} s", flush=True)
        """,
        deadline_s=30.0,
    )
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    assert float(out.split("stopped after ")[1].split()[0]) < 1.0, out


def test_a_process_that_does_not_stop_exits_at_the_deadline_and_says_where_it_hung() -> None:
    proc = _start(
        """
        print("ready", flush=True)
        lock = threading.Lock()
        lock.acquire()
        lock.acquire()  # never returns: the handler runs, then the acquire goes on waiting
        """,
        deadline_s=1.0,
    )
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == EXIT_STOP_OVERDUE, out
    assert time.monotonic() - t0 < 10.0
    assert "stop overdue: exiting" in out and "signal=15" in out
    assert "most recent call first" in out  # every thread's stack


def test_uninstall_puts_the_previous_handler_back() -> None:
    proc = _start(
        """
        signals.uninstall()
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
        print("ready", flush=True)
        time.sleep(60)
        """,
        deadline_s=30.0,
    )
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=30)
    assert proc.returncode == -signal.SIGTERM


def test_a_signal_while_the_main_thread_holds_the_stop_events_lock_still_stops_in_time() -> None:
    """A second signal arrived while the first one's handler was inside ``stop.set()``:
    setting the event from the handler deadlocked the main thread on the event's own lock,
    and the watcher, blocked on it too, never armed the deadline (an agent outlived its
    killed launcher by minutes)."""
    proc = _start(
        """
        print("ready", flush=True)
        with stop._cond:  # what the handler interrupts: the event's lock held
            signal.raise_signal(signal.SIGTERM)
            time.sleep(60)
        """,
        deadline_s=1.0,
    )
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == EXIT_STOP_OVERDUE, out
    assert "stop overdue: exiting" in out
