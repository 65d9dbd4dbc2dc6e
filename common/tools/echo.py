"""``tandem echo KEY``: print the messages on a key, decoded, as they arrive.

A relative key (``robot/1/state``) lives under the root; wildcards (``*/error``) work. Each
message is decoded as its key's type (:meth:`common.keys.Keys.message_type`) with the bus's
checks; one that does not decode is printed as ``<key>: undecodable: <reason>``, a key of no
known type as its raw JSON. Output: ``<key>: <json>`` a line, or with ``--json`` the JSON
document alone. ``--count N`` stops after N messages (exit 0); ``--timeout S`` gives up
after S seconds (exit 1 if fewer than N came).
"""

from __future__ import annotations

import argparse
import json
import queue
import sys
import time

import zenoh

from common import messages as m
from common.bus import decode
from common.keys import Keys
from common.tools.connect import add_options, open_bus, resolve, zenoh_reason


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tandem echo", description=__doc__.splitlines()[0])
    p.add_argument("key", help="key expression, relative to the root or absolute")
    add_options(p)
    p.add_argument("--count", "-n", type=int, default=0, help="stop after N messages")
    p.add_argument("--timeout", type=float, default=0.0, help="give up after S seconds")
    p.add_argument("--json", action="store_true", help="the JSON documents alone, one a line")
    return p


def render(keys: Keys, key: str, payload: bytes) -> str:
    """One message as a JSON text (decoded as its key's type), or why it does not decode."""
    kind = keys.message_type(key)
    try:
        if kind is None:
            return json.dumps(json.loads(payload))
        return m.encode(decode(payload, kind)).decode()
    except (m.DecodeError, ValueError) as exc:
        return json.dumps({"undecodable": str(exc)[:500]})


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.count < 0 or args.timeout < 0:
        parser().error("--count and --timeout must not be negative")
    got: queue.SimpleQueue[zenoh.Sample] = queue.SimpleQueue()
    deadline = time.monotonic() + args.timeout if args.timeout else None
    printed = 0
    with open_bus(args) as bus:
        key = resolve(bus.keys.root, args.key)
        try:
            zenoh.KeyExpr(key)
        except zenoh.ZError as exc:
            parser().error(f"invalid key {key!r}: {zenoh_reason(exc)}")
        bus.subscribe_raw(key, got.put)
        try:
            while not args.count or printed < args.count:
                wait = None if deadline is None else deadline - time.monotonic()
                if wait is not None and wait <= 0:
                    break
                try:
                    sample = got.get(timeout=wait)
                except queue.Empty:
                    break
                sample_key = str(sample.key_expr)
                text = render(bus.keys, sample_key, sample.payload.to_bytes())
                print(text if args.json else f"{sample_key}: {text}", flush=True)
                printed += 1
        except KeyboardInterrupt:
            return 0
    if args.count and printed < args.count:
        got_text = f"{printed} of {args.count} messages in {args.timeout:g} s"
        print(f"tandem echo: {got_text}", file=sys.stderr)
        return 1
    return 0
