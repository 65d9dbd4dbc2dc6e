"""``tandem replay --to-bus``: a recorded run back onto Zenoh, like ``ros2 bag play``.

Every tandem message (the JSON channels; the derived Foxglove and ROS 2 ones are views of
them) is put on its key at the recorded pace of run time (``log_time``,
:mod:`services.recorder.timeline`) × ``rate``:

- ``start_s`` / ``end_s``: only the part of the run from ``start_s`` to ``end_s`` seconds of
  run time after the first message it would put (in a run with a simulator, the first
  clock: sim time);
- ``topics``: only keys matching a regular expression; the recorded ``sim/clock`` is put
  whatever the filter (``clock=False`` leaves it out), so a service re-run against the
  replay follows the recorded sim time;
- pause and resume: :meth:`Player.pause` / :meth:`Player.resume` / :meth:`Player.toggle`,
  which the command ``<root>/cmd/replay`` (:class:`~common.messages.ReplayCmd`) and, on a
  terminal, the space bar call; while paused nothing is put and the clock stands.
"""

from __future__ import annotations

import re
import threading
import time
from collections.abc import Callable, Iterator

from services.recorder.reading import RecordedMessage

Put = Callable[[str, bytes], None]


class Player:
    """Puts messages at their recorded pace; pausable from any thread."""

    def __init__(
        self,
        put: Put,
        *,
        rate: float = 1.0,
        start_s: float = 0.0,
        end_s: float | None = None,
        topics: str | None = None,
        clock_key: str | None = None,
    ) -> None:
        self.put = put
        self.rate = rate
        self.start_s = start_s
        self.end_s = end_s
        self.pattern = re.compile(topics) if topics else None
        self.clock_key = clock_key
        """The run's ``sim/clock`` key, put whatever ``topics`` says (None: as ``topics`` says)."""
        self.sent = 0
        self._running = threading.Event()
        self._running.set()
        self._stopped = threading.Event()
        self.paused_s = 0.0
        """Wall time spent paused so far, s."""

    # -- control (any thread) ----------------------------------------------------------------

    @property
    def paused(self) -> bool:
        return not self._running.is_set()

    def pause(self) -> None:
        self._running.clear()

    def resume(self) -> None:
        self._running.set()

    def toggle(self) -> None:
        if self.paused:
            self.resume()
        else:
            self.pause()

    def stop(self) -> None:
        self._stopped.set()
        self._running.set()

    # -- playing -----------------------------------------------------------------------------

    def wanted(self, key: str) -> bool:
        if "/alive/" in key:
            return False  # liveliness is a token, not a publication
        if self.pattern is None or key == self.clock_key:
            return True
        return bool(self.pattern.search(key))

    def play(self, messages: Iterator[RecordedMessage]) -> int:
        """Put ``messages`` (file order); returns how many were put."""
        first_ns: int | None = None
        start_wall = time.monotonic()
        for msg in messages:
            if self._stopped.is_set():
                break
            if not self.wanted(msg.key):
                continue
            if first_ns is None:
                first_ns = msg.log_time_ns
            offset_s = (msg.log_time_ns - first_ns) / 1e9
            if offset_s < self.start_s:
                continue
            if self.end_s is not None and offset_s > self.end_s:
                continue  # file order is not time order: later records may still be due
            if self.rate > 0:
                self._wait_until(start_wall + (offset_s - self.start_s) / self.rate)
            if self._stopped.is_set():
                break
            self.put(msg.key, msg.payload)
            self.sent += 1
        return self.sent

    def _wait_until(self, due: float) -> None:
        """Sleep until ``due`` (monotonic s) plus the time spent paused."""
        while not self._stopped.is_set():
            if self.paused:
                began = time.monotonic()
                self._running.wait()
                self.paused_s += time.monotonic() - began
                continue
            delay = due + self.paused_s - time.monotonic()
            if delay <= 0:
                return
            self._running.wait(0)  # a pause during the sleep is seen within 50 ms
            time.sleep(min(delay, 0.05))


def keyboard(player: Player) -> threading.Thread | None:
    """On a terminal: the space bar pauses and resumes, ``q`` stops. None if stdin is not one."""
    import sys

    if not sys.stdin.isatty():
        return None
    import termios
    import tty

    def read() -> None:
        fd = sys.stdin.fileno()
        saved = termios.tcgetattr(fd)
        try:
            tty.setcbreak(fd)
            while not player._stopped.is_set():
                char = sys.stdin.read(1)
                if char == " ":
                    player.toggle()
                    print("paused" if player.paused else "playing", file=sys.stderr)
                elif char in ("q", ""):
                    player.stop()
        finally:
            termios.tcsetattr(fd, termios.TCSADRAIN, saved)

    thread = threading.Thread(target=read, name="replay-keys", daemon=True)
    thread.start()
    return thread
