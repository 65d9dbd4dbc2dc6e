"""The run's timeline: sim time that keeps going forward across simulator resets.

Viewers (Foxglove, Rerun's MCAP loader, ``ros2 bag play``) put a file's messages on its
``log_time``; the recorder writes *run time* there, so every viewer's default timeline is the
physics' clock, not the wall clock:

- run time = the epoch's offset + the header's sim time (``Header.stamp``), ns;
- a ``sim/clock`` whose stamp is lower than the previous clock's starts a new epoch (a
  simulator reset: ``cmd/sim/reset``, or a restarted simulator): its offset is the previous
  epoch's last run time plus one tick, so run time never goes back and a reset run reads as
  one timeline (the header's own stamp stays in the payload);
- a message without a readable header (a command typed with ``zenoh put``, a liveliness
  change, a foreign payload) is put at the newest clock's run time (before any clock: the
  newest header's, 0 before any).

The wall clock at reception goes to ``publish_time``. A message of the old epoch that comes
after the reset's first clock (a state of the tick before) is placed by the new epoch's
offset, up to one tick's worth of messages, at most :data:`STALE_S` ahead of the clock;
further than that it keeps the old epoch's offset.
"""

from __future__ import annotations

TICK_NS = round(1e9 / 60)
"""One control tick, ns (``model.T`` = 1/60 s): the gap left between two epochs."""
STALE_S = 1.0
"""A stamp this far ahead of the newest clock after a reset belongs to the old epoch, s."""


class RunClock:
    """Maps header stamps (sim time, s) to run time (ns), counting resets."""

    def __init__(self) -> None:
        self.offset_ns = 0
        """Run time at sim time 0 of the current epoch, ns."""
        self._previous_offset_ns = 0
        self.clock_ns = 0
        """The newest ``sim/clock``'s run time, ns."""
        self._clock_stamp_ns = -1
        """The newest ``sim/clock``'s own stamp, ns (-1: none yet)."""
        self.resets = 0
        """Epochs started after the first (simulator resets seen)."""
        self._latest_ns = 0
        """The newest header's run time before any clock, ns."""

    def on_clock(self, stamp_ns: int) -> int:
        """A ``sim/clock`` stamped ``stamp_ns``; returns its run time, ns."""
        if 0 <= stamp_ns < self._clock_stamp_ns:
            self._previous_offset_ns = self.offset_ns
            self.offset_ns = self.clock_ns + TICK_NS - stamp_ns
            self.resets += 1
        self._clock_stamp_ns = stamp_ns
        self.clock_ns = self.offset_ns + stamp_ns
        return self.clock_ns

    def at(self, stamp_ns: int | None) -> int:
        """Run time of a message stamped ``stamp_ns`` (None: no readable header), ns."""
        if stamp_ns is None:
            return self.clock_ns if self._clock_stamp_ns >= 0 else self._latest_ns
        if self._clock_stamp_ns < 0:
            self._latest_ns = max(self._latest_ns, stamp_ns)
        if (
            self.resets
            and self._clock_stamp_ns >= 0
            and stamp_ns - self._clock_stamp_ns > STALE_S * 1e9
        ):
            return max(0, self._previous_offset_ns + stamp_ns)
        return max(0, self.offset_ns + stamp_ns)
