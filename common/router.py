"""A Zenoh router run with zenoh-python (``tandem router`` / ``python -m common.router``).

Listen endpoints come from ``--listen`` (repeatable) or ``TANDEM_ROUTER_LISTEN``
(comma-separated), default ``tcp/127.0.0.1:7447``. In a container listen on
``tcp/0.0.0.0:7447`` and publish the port on 127.0.0.1 only.
"""

from __future__ import annotations

import argparse
import os
import threading

import zenoh

from common.bus import tune_transmission
from common.logs import get_logger
from common.stopping import StopSignals

DEFAULT_LISTEN = "tcp/127.0.0.1:7447"


def router_config(listen: list[str], config_file: str | None = None) -> zenoh.Config:
    conf = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    conf.insert_json5("mode", '"router"')
    tune_transmission(conf)
    conf.insert_json5("listen/endpoints", "[" + ", ".join(f'"{e}"' for e in listen) + "]")
    # Peers find the router by its endpoint, never by multicast on the host's network.
    conf.insert_json5("scouting/multicast/enabled", "false")
    return conf


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    parser = parser or argparse.ArgumentParser(prog="tandem router", description=__doc__)
    parser.add_argument(
        "--listen",
        action="append",
        help="endpoint to listen on (repeatable; default tcp/127.0.0.1:7447)",
    )
    parser.add_argument("--config", help="zenoh JSON5 config file applied first")
    return parser


def run(args: argparse.Namespace) -> int:
    log = get_logger("router")
    listen = args.listen or [
        e.strip()
        for e in os.environ.get("TANDEM_ROUTER_LISTEN", DEFAULT_LISTEN).split(",")
        if e.strip()
    ]
    stop = threading.Event()
    StopSignals(stop, log).install()
    session = zenoh.open(router_config(listen, args.config))
    log.info("router up", listen=",".join(listen), zid=str(session.zid()))
    stop.wait()
    session.close()
    log.info("router stopped")
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(build_parser().parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
