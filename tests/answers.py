"""What a running deployment answers: every ``Error`` under its root, each service's status.

For the tests that send a deployment bad inputs (tests/test_input_limits.py,
tests/test_fuzz.py) and check that each is answered and that every service runs on.
"""

from __future__ import annotations

import threading

from common import messages as m
from common.bus import Bus
from tests.conftest import wait_for

DECODE_REASONS = ("invalid ", "malformed JSON", "payload of ", "payload nested ")
"""How a :class:`~common.messages.DecodeError`'s reason starts (the schema's refusals)."""


class ErrorLog:
    """Every ``Error`` published on ``<root>/*/error``, in arrival order."""

    def __init__(self, bus: Bus) -> None:
        self._lock = threading.Lock()
        self._got: list[m.Error] = []
        bus.subscribe(f"{bus.keys.root}/*/error", m.Error, self._add, lambda *a: None)

    def _add(self, _key: str, err: m.Error) -> None:
        with self._lock:
            self._got.append(err)

    def mark(self) -> int:
        """A position in the log: :meth:`since` it."""
        with self._lock:
            return len(self._got)

    def since(self, start: int, key: str | None = None) -> list[m.Error]:
        """The errors after ``start`` (about ``key`` only, if given)."""
        with self._lock:
            return [e for e in self._got[start:] if key is None or e.key == key]

    def wait(self, start: int, key: str, services: set[str], timeout: float = 20) -> list[m.Error]:
        """Until each of ``services`` has answered an input on ``key`` since ``start``."""
        wait_for(
            lambda: {e.service for e in self.since(start, key)} >= services,
            timeout=timeout,
            what=f"errors on {key} from {sorted(services)}",
        )
        return self.since(start, key)


def status_of(bus: Bus, service: str, timeout: float = 5.0) -> m.Status | None:
    """The service's status reply, or None if it does not answer."""
    replies = bus.get(bus.keys.status(service), timeout=timeout)
    ok = [payload for _key, payload, good in replies if good]
    return m.decode(ok[0], m.Status) if ok else None


def assert_ticking(bus: Bus, *services: str, timeout: float = 30) -> None:
    """Each service answers its status, and its tick moves on (no reset, no stall)."""
    before = {s: status_of(bus, s) for s in services}
    assert all(before.values()), before

    def moved_on(s: str) -> bool:
        now = status_of(bus, s)
        return now is not None and now.tick > before[s].tick  # type: ignore[union-attr]

    wait_for(
        lambda: all(moved_on(s) for s in services),
        timeout=timeout,
        what=f"{', '.join(services)} to tick on",
    )
