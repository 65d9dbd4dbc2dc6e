"""Messages lost per publishing session, from the sources' sequence numbers.

Every :class:`common.bus.TypedPublisher` puts its header's ``seq`` as zenoh source info
(``source_sn``) under its own entity id (the session's zid and the publisher's eid), so a
publisher is ``(key, zid/eid)``: two sessions of the same service name, from this run or
another on the same router, are counted apart. A gap in ``source_sn`` counts as lost; a
lower number than expected means the publisher restarted, which is counted, not lost.
Samples without source info (the ``zenoh`` CLI, one-off ``Bus.put``) carry nothing to check:
they are counted per key as *unchecked*, so a summary can say where loss could not be seen.
"""

from __future__ import annotations


class LossCounter:
    """Gaps per ``(key, source)``; samples with no sequence number counted per key."""

    def __init__(self) -> None:
        self._next: dict[tuple[str, str], int] = {}
        self.lost: dict[str, int] = {}
        """Messages lost per ``key#source``."""
        self.received: dict[str, int] = {}
        self.restarts: dict[str, int] = {}
        self.unchecked: dict[str, int] = {}
        """Messages per key that had no sequence number to check."""
        self.missed = 0
        """Messages the recorder received but did not write (it stopped recording)."""

    def observe(self, key: str, source: str | None, seq: int | None) -> None:
        """One received sample: ``source`` is ``zid/eid`` (None: no source info)."""
        if source is None or seq is None:
            self.unchecked[key] = self.unchecked.get(key, 0) + 1
            return
        name = f"{key}#{source}"
        expected = self._next.get((key, source))
        self.received[name] = self.received.get(name, 0) + 1
        if expected is not None:
            if seq > expected:
                self.lost[name] = self.lost.get(name, 0) + seq - expected
            elif seq < expected:
                self.restarts[name] = self.restarts.get(name, 0) + 1
        self.lost.setdefault(name, 0)
        self._next[(key, source)] = seq + 1

    @property
    def total_lost(self) -> int:
        """Gaps seen plus messages received but not written."""
        return sum(self.lost.values()) + self.missed

    @property
    def total_unchecked(self) -> int:
        return sum(self.unchecked.values())

    def metadata(self) -> dict[str, str]:
        """The MCAP ``loss`` metadata record (all values strings)."""
        return {
            "total_lost": str(self.total_lost),
            "missed": str(self.missed),
            "unchecked": str(self.total_unchecked),
            **{f"lost:{k}": str(v) for k, v in sorted(self.lost.items()) if v},
            **{f"unchecked:{k}": str(v) for k, v in sorted(self.unchecked.items())},
        }
