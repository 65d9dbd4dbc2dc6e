"""Recent messages of one stream by control tick, for lockstep's exact reads.

In lockstep a receiver often must use a sender's message of an exact earlier tick (an agent
its partner's state of k − 1, the MPC both states of k − 1), even when the sender is
quicker and its tick-k message is already in: taking the newest would make a run depend on
process timing. :class:`ByTick` keeps the last few messages by tick and answers "the newest
at or before tick j".
"""

from __future__ import annotations

from typing import Generic, TypeVar

M = TypeVar("M")


class ByTick(Generic[M]):
    """Messages of one sender by tick; the sender's ticks going back (a simulator reset)
    forgets the old run.

    ``keep``: messages more than this many ticks behind the newest are dropped — except the
    newest of those, so a stream sent only now and then (footsteps, on change) still has an
    answer for every tick after it.
    """

    def __init__(self, keep: int = 8) -> None:
        self.keep = keep
        self._by_tick: dict[int, M] = {}

    def add(self, tick: int, msg: M) -> None:
        if self._by_tick and tick <= max(self._by_tick):
            self._by_tick.clear()  # the ticks went back: a new run
        self._by_tick[tick] = msg
        old = [t for t in self._by_tick if t < tick - self.keep]
        for t in old[:-1] if old else ():
            del self._by_tick[t]

    def __contains__(self, tick: object) -> bool:
        return tick in self._by_tick

    def at_or_before(self, tick: int) -> M | None:
        """The newest message of a tick ≤ ``tick``, or None."""
        ticks = [t for t in self._by_tick if t <= tick]
        return self._by_tick[max(ticks)] if ticks else None

    def newest(self) -> M | None:
        return self._by_tick[max(self._by_tick)] if self._by_tick else None
