"""How a tandem process stops on SIGINT or SIGTERM: at once, and within a bound.

Python runs a signal's handler on the main thread only, between two bytecodes, while the
kernel may deliver the signal to any thread (zenoh's included): a main thread blocked in
native code would see the stop late or never. So :class:`StopSignals` reads the wake-up
byte that the C-level handler writes (:func:`signal.set_wakeup_fd`) on a thread of its own,
which sets the stop event as soon as the signal arrives, whichever thread got it; the
Python-level handler takes no lock, so a second signal during the first one's handling
cannot deadlock the main thread.

From that moment the process has :data:`STOP_DEADLINE_S` to exit. Past it, the watcher logs
that the stop is overdue, dumps every thread's stack to stderr and exits with
:data:`EXIT_STOP_OVERDUE`, so no process outlives its stop, e.g. when the launcher dies by
``kill -9`` and its children get SIGTERM from the kernel (``PR_SET_PDEATHSIG``).
"""

from __future__ import annotations

import contextlib
import faulthandler
import os
import signal
import socket
import threading
from collections.abc import Callable
from typing import Any

from common.logs import Logger, to_file

STOP_DEADLINE_S = 20.0
"""Seconds from SIGINT/SIGTERM to a forced exit; below the launcher's stop budget."""
EXIT_STOP_OVERDUE = 70
"""Exit status of a process that did not stop within :data:`STOP_DEADLINE_S`."""
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopSignals:
    """SIGINT/SIGTERM → ``on_signal(signum)`` on the main thread and ``stop.set()`` at once.

    :meth:`install` from the main thread; :meth:`uninstall` puts the previous handlers back.
    A deadline armed by a signal stays armed after :meth:`uninstall`: it bounds the whole
    rest of the process, its interpreter shutdown included.
    """

    def __init__(
        self,
        stop: threading.Event,
        log: Logger,
        on_signal: Callable[[int], None] | None = None,
        deadline_s: float = STOP_DEADLINE_S,
    ) -> None:
        self.stop = stop
        self.log = log
        self.on_signal = on_signal
        self.deadline_s = deadline_s
        self._previous: dict[int, Any] = {}
        self._previous_fd = -1
        self._reader: socket.socket | None = None
        self._writer: socket.socket | None = None
        self._done = threading.Event()

    def install(self) -> None:
        """Install the handlers and the wake-up watcher (main thread only)."""
        self._reader, self._writer = socket.socketpair()
        self._writer.setblocking(False)
        self._reader.settimeout(0.5)
        for sig in SIGNALS:
            self._previous[sig] = signal.signal(sig, self._handle)
        self._previous_fd = signal.set_wakeup_fd(self._writer.fileno(), warn_on_full_buffer=False)
        threading.Thread(target=self._watch, name="stop-signals", daemon=True).start()

    def uninstall(self) -> None:
        """The previous handlers and wake-up fd back; the watcher ends (main thread only)."""
        if self._reader is None:
            return
        signal.set_wakeup_fd(self._previous_fd)
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._done.set()

    def _handle(self, signum: int, _frame: object) -> None:
        """The Python-level handler, on the main thread: takes no lock. It interrupts the
        main thread wherever it is, possibly inside ``stop.set()`` itself (a second signal
        during the first one's handler) with the event's lock held; the watcher sets the
        stop, from the wake-up byte every signal writes."""
        if self.on_signal is not None:
            self.on_signal(signum)

    def _watch(self) -> None:
        assert self._reader is not None and self._writer is not None
        while not self._done.is_set():
            try:
                byte = self._reader.recv(1)
            except TimeoutError:
                continue
            if byte and byte[0] in SIGNALS:
                # The deadline first: nothing the stop waits for may keep it from firing.
                threading.Thread(
                    target=self._overdue_after, args=(byte[0],), name="stop-deadline", daemon=True
                ).start()
                self.stop.set()
                return
        self._reader.close()
        self._writer.close()

    def _overdue_after(self, signum: int) -> None:
        """Sleep out the deadline; if the process still lives, say why and exit."""
        threading.Event().wait(self.deadline_s)
        line = self.log.format(
            "error",
            "stop overdue: exiting",
            signal=signum,
            deadline_s=self.deadline_s,
            threads=",".join(t.name for t in threading.enumerate()),
        )
        # Straight to fd 2: the log lock or stderr's buffer may be what holds the process.
        to_file(line)
        with contextlib.suppress(OSError):
            os.write(2, (line + "\n").encode())
            faulthandler.dump_traceback(all_threads=True)
        os._exit(EXIT_STOP_OVERDUE)
