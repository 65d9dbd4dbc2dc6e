"""``tandem status``: every service's health in one table.

The liveliness tokens ``<root>/alive/*`` say which services are up; one query on
``<root>/*/status`` gets every status at once. A service that is alive but does not answer
is ``no answer``; one of :data:`common.keys.SERVICES` with no token is ``down``. Exit status
0 if every service known is running, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import sys

from common import messages as m
from common.bus import Bus, decode
from common.keys import SERVICES
from common.tools import table
from common.tools.connect import add_options, open_bus


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tandem status", description=__doc__.splitlines()[0])
    add_options(p)
    p.add_argument("--timeout", type=float, default=3.0, help="seconds to wait for answers")
    p.add_argument("--json", action="store_true", help="one JSON document per service")
    return p


def gather(bus: Bus, timeout: float) -> dict[str, m.Status | str]:
    """Per service name: its status, or why there is none (``down``, ``no answer``)."""
    root = bus.keys.root
    alive = {key.rsplit("/", 1)[1] for key in bus.alive(f"{root}/alive/*", timeout=timeout)}
    found: dict[str, m.Status | str] = {}
    for _key, payload, ok in bus.get(f"{root}/*/status", timeout=timeout):
        if ok:
            try:
                status = decode(payload, m.Status)
            except m.DecodeError:
                continue
            found[status.service] = status
    out: dict[str, m.Status | str] = {}
    for name in [*SERVICES, *sorted((alive | set(found)) - set(SERVICES))]:
        out[name] = found.get(name) or ("no answer" if name in alive else "down")
    return out


def _counters(status: m.Status) -> str:
    rx = sum(v for k, v in status.counters.items() if k.startswith("rx."))
    return f"rx={rx} errors={status.counters.get('errors', 0)}"


def rows(found: dict[str, m.Status | str]) -> list[list[object]]:
    out: list[list[object]] = []
    for name, s in found.items():
        if isinstance(s, str):
            out.append([name, s, "", "", "", ""])
        else:
            error = s.last_error if len(s.last_error) <= 60 else s.last_error[:57] + "..."
            out.append([name, s.state, s.tick, f"{s.uptime_s:.1f}", _counters(s), error or "-"])
    return out


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    with open_bus(args) as bus:
        found = gather(bus, args.timeout)
    if args.json:
        for name, s in found.items():
            doc = {"service": name, "state": s} if isinstance(s, str) else json.loads(m.encode(s))
            print(json.dumps(doc))
    else:
        header = ["service", "state", "tick", "uptime_s", "counters", "last error"]
        print(table.render(header, rows(found)))
    running = all(not isinstance(s, str) and s.state == "running" for s in found.values())
    if not running:
        print("tandem status: not every service is running", file=sys.stderr)
    return 0 if running else 1
