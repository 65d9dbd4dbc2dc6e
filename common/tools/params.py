"""``tandem params SERVICE [NAME]``: a service's parameters, or one of them.

A get on ``<root>/<service>/params`` answers the whole scenario (the queryable takes no
selector); the one parameter ``NAME`` (dotted, ``mpc.Q_d``) is picked here. Without NAME:
every parameter as ``section.field = value`` lines, the run-time writable ones marked
``(writable)``. ``--json``: the value (or the whole reply) as JSON. Changing one is
``tandem send SERVICE/params '{"name": NAME, "value": V}'``.
"""

from __future__ import annotations

import argparse
import json
import sys

from common import messages as m
from common.bus import decode
from common.tools.connect import BadArgument, add_options, open_bus


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tandem params", description=__doc__.splitlines()[0])
    p.add_argument("service", help="e.g. central_mpc, robot_agent.1")
    p.add_argument("name", nargs="?", help="one parameter, dotted (mpc.Q_d)")
    add_options(p)
    p.add_argument("--timeout", type=float, default=3.0, help="seconds to wait for the reply")
    p.add_argument("--json", action="store_true", help="JSON output")
    return p


def flatten(values: dict[str, object]) -> dict[str, object]:
    """``{"mpc": {"Q_d": 1}}`` → ``{"mpc.Q_d": 1}`` (one level: sections, then fields)."""
    out: dict[str, object] = {}
    for section, fields in values.items():
        if isinstance(fields, dict):
            out.update({f"{section}.{k}": v for k, v in fields.items()})
        else:
            out[section] = fields
    return out


def fetch(args: argparse.Namespace) -> m.Params | None:
    with open_bus(args) as bus:
        replies = bus.get(bus.keys.params(args.service), timeout=args.timeout)
    for _key, payload, ok in replies:
        if ok:
            return decode(payload, m.Params)
    return None


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    params = fetch(args)
    if params is None:
        print(f"tandem params: {args.service} does not answer (see tandem status)", file=sys.stderr)
        return 1
    flat = flatten(params.values)
    if args.name is not None:
        if args.name not in flat:
            raise BadArgument(f"{args.service} has no parameter {args.name!r}")
        value = flat[args.name]
        print(json.dumps(value) if args.json else f"{args.name} = {json.dumps(value)}")
        return 0
    if args.json:
        print(
            json.dumps(
                {"service": params.service, "values": params.values, "writable": params.writable}
            )
        )
        return 0
    for name, value in flat.items():
        mark = "  (writable)" if name in params.writable else ""
        print(f"{name} = {json.dumps(value)}{mark}")
    return 0
