"""The lockstep input rule: which tick's messages a receiver's tick k reads.

In lockstep, tick k reads its inputs of tick k − 1 — never newer ones, even when a quicker
sender's tick-k message is already in, or a run would depend on process timing. Where a
sender skipped k − 1 (its sensors dropped out) the newest from before k stands in. Real time
reads the latest and never waits.

Two kinds of receiver:

- a *downstream* one (the central MPC: it solves after the agents of the same tick could
  have) on the first tick it handles (a start, a simulator reset, its own restart) has no
  k − 1 and reads tick k's own messages;
- a *peer* (an agent reading its partner, who computes tick k at the same time) reads
  nothing newer than k − 1 ever: at tick 0 that is nothing.

:class:`Lockstep` keeps the last tick a receiver handled and says which tick's messages its
next tick reads; :func:`arrived` and :func:`read` answer that over a
:class:`~common.ticks.ByTick`. The agent service, the MPC service and the in-process
composition (:mod:`common.loop`) all use this rule.
"""

from __future__ import annotations

from typing import Any, TypeVar

from common.ticks import ByTick

M = TypeVar("M")


class Lockstep:
    """One receiver's lockstep rule over the ticks it handles.

    ``own_first``: on the first tick handled (tick k − 1 was not the one handled before),
    read tick k's own messages (a downstream receiver); False: tick k − 1's (a peer).
    """

    def __init__(self, *, own_first: bool) -> None:
        self.own_first = own_first
        self.last = -1
        """The last tick handled (−1: none yet)."""

    def basis(self, tick: int, *, realtime: bool = False) -> int | None:
        """The tick whose messages tick ``tick`` reads (None: real time, the latest).

        k − 1, or k itself for a downstream receiver on the first tick it handles. A basis
        below 0 (a peer's tick 0) has no messages.
        """
        if realtime:
            return None
        if self.own_first and not (tick > 0 and tick - 1 == self.last):
            return tick
        return tick - 1

    def handled(self, tick: int) -> None:
        """Tick ``tick`` is done: the next tick's basis follows from it."""
        self.last = tick


def arrived(stream: ByTick[Any], basis: int | None, *, coming: bool = True) -> bool:
    """Whether a tick reading ``basis`` from ``stream`` may go ahead: its message of tick
    ``basis`` is in, or none will come (real time waits for nothing; a basis below 0 has
    none; ``coming`` False: its sender is gone or did not sense on that tick)."""
    return basis is None or basis < 0 or not coming or basis in stream


def read(stream: ByTick[M], basis: int | None) -> M | None:
    """The message a tick with ``basis`` reads: the newest of a tick ≤ ``basis`` (the
    newest at all when ``basis`` is None), or None."""
    return stream.newest() if basis is None else stream.at_or_before(basis)
