"""``tandem topics``: the keys on the live bus, what travels on them and who publishes.

It subscribes to ``<root>/**`` for a window (``--for``, seconds) and lists every key a sample
arrived on: its message type (:meth:`common.keys.Keys.message_type`), how many samples came,
and the publishers: the ``sender`` in each message's header, and the zenoh session ids of the
source info (:class:`common.bus.TypedPublisher` attaches one). ``--rates`` adds the rate,
samples a second between the first and the last one. Only the header is decoded, so a busy
bus costs little. Queryables (``…/status``, ``…/params``) answer gets and are not listed.
"""

from __future__ import annotations

import argparse
import json
import threading
import time
from dataclasses import dataclass, field

import msgspec
import zenoh

from common import messages as m
from common.keys import Keys
from common.tools import table
from common.tools.connect import add_options, open_bus


class _Headed(msgspec.Struct):
    """Just the header of a message (every other field ignored)."""

    header: m.Header | None = None


_HEADER = msgspec.json.Decoder(_Headed)


@dataclass
class Seen:
    """What arrived on one key."""

    count: int = 0
    first: float = 0.0
    last: float = 0.0
    senders: set[str] = field(default_factory=set)
    sessions: set[str] = field(default_factory=set)

    def rate(self) -> float | None:
        """Samples a second between the first and the last (None below two samples)."""
        span = self.last - self.first
        return (self.count - 1) / span if self.count > 1 and span > 0 else None


class Watch:
    """Counts samples per key, on zenoh's receiving thread."""

    def __init__(self) -> None:
        self.seen: dict[str, Seen] = {}
        self._lock = threading.Lock()

    def __call__(self, sample: zenoh.Sample) -> None:
        now = time.monotonic()
        key = str(sample.key_expr)
        sender = None
        try:
            headed = _HEADER.decode(sample.payload.to_bytes())
            sender = headed.header.sender if headed.header is not None else None
        except (msgspec.DecodeError, msgspec.ValidationError):
            pass
        info = sample.source_info
        session = str(info.source_id.zid) if info is not None and info.source_id else None
        with self._lock:
            s = self.seen.setdefault(key, Seen(first=now))
            s.count += 1
            s.last = now
            if sender:
                s.senders.add(sender)
            if session:
                s.sessions.add(session)

    def snapshot(self) -> dict[str, Seen]:
        with self._lock:
            return dict(sorted(self.seen.items()))


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tandem topics", description=__doc__.splitlines()[0])
    add_options(p)
    p.add_argument("--for", dest="window", type=float, default=2.0, help="seconds to listen")
    p.add_argument("--rates", action="store_true", help="add each key's rate (Hz)")
    p.add_argument("--json", action="store_true", help="one JSON document per key")
    return p


def describe(keys: Keys, key: str, s: Seen, rates: bool) -> dict[str, object]:
    kind = keys.message_type(key)
    doc: dict[str, object] = {
        "key": key,
        "type": kind.__name__ if kind is not None else "?",
        "count": s.count,
        "publishers": sorted(s.senders),
        "sessions": sorted(s.sessions),
    }
    if rates:
        rate = s.rate()
        doc["rate_hz"] = round(rate, 2) if rate is not None else None
    return doc


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.window <= 0:
        parser().error("--for must be positive")
    watch = Watch()
    with open_bus(args) as bus:
        bus.subscribe_raw(bus.keys.everything, watch)
        time.sleep(args.window)
        seen = watch.snapshot()
        docs = [describe(bus.keys, k, s, args.rates) for k, s in seen.items()]
    if args.json:
        for doc in docs:
            print(json.dumps(doc))
        return 0
    header = ["key", "type", "count", *(["rate_hz"] if args.rates else []), "publishers"]
    rows = [
        [
            d["key"],
            d["type"],
            d["count"],
            *([f"{d['rate_hz']:.1f}" if d["rate_hz"] is not None else "-"] if args.rates else []),
            ", ".join(d["publishers"]) or ", ".join(d["sessions"]) or "?",  # type: ignore[arg-type]
        ]
        for d in docs
    ]
    print(table.render(header, rows))
    if not docs:
        print(f"(nothing published under {bus.keys.root}/ in {args.window:g} s)")
    return 0
