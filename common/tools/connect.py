"""The options every live tool takes (``--endpoint``, ``--root``) and the session they open.

A router that cannot be reached is :class:`Unreachable`, which :mod:`common.cli` reports in
one line with a non-zero exit status.
"""

from __future__ import annotations

import argparse
import json
import os
import re

import zenoh

from common.bus import DEFAULT_ENDPOINT, Bus, BusConfig
from common.keys import OPERATOR, root_from_env


class Unreachable(Exception):
    """No router answers at the endpoint given."""


def add_options(parser: argparse.ArgumentParser) -> None:
    """``--endpoint`` (default ``TANDEM_ZENOH_CONNECT``) and ``--root`` (``TANDEM_ROOT``)."""
    parser.add_argument(
        "--endpoint",
        default=os.environ.get("TANDEM_ZENOH_CONNECT", DEFAULT_ENDPOINT),
        help="router endpoint(s), comma-separated (default: %(default)s)",
    )
    parser.add_argument("--root", default=root_from_env(), help="key root (default: %(default)s)")


def open_bus(args: argparse.Namespace) -> Bus:
    """A client session on the router ``args.endpoint`` under ``args.root``."""
    base = BusConfig.from_env()
    endpoints = tuple(e.strip() for e in args.endpoint.split(",") if e.strip())
    config = BusConfig(
        connect=endpoints,
        mode=base.mode,
        config_file=base.config_file,
        root=args.root,
        secrets=base.secrets,  # TANDEM_SECRETS: a secure deployment, as the operator
        host=base.host,
        user=base.user or OPERATOR,
    )
    try:
        return Bus(config, sender="cli")
    except zenoh.ZError as exc:
        raise Unreachable(f"no router at {args.endpoint}: {zenoh_reason(exc)}") from None


def zenoh_reason(exc: Exception) -> str:
    """A zenoh error's message without the Rust source location it ends with."""
    return re.split(r"\s+at /\S+:\d+\.?$", str(exc).strip())[0]


def resolve(root: str, key: str) -> str:
    """A key as given on the command line: relative keys (``robot/1/state``) live under
    ``root``; a key already under it stays as it is."""
    return key if key == root or key.startswith(root + "/") else f"{root}/{key.lstrip('/')}"


def parse_json(text: str, what: str) -> object:
    """Parse a JSON argument; a bad one is an ``argparse``-style usage error (exit 2)."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise BadArgument(f"{what} is not JSON: {exc}") from None


class BadArgument(Exception):
    """An argument that parses but cannot be used (exit 2)."""
