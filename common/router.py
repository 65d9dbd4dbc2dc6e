"""A Zenoh router run with zenoh-python (``tandem router`` / ``python -m common.router``).

Listen endpoints come from ``--listen`` (repeatable) or ``TANDEM_ROUTER_LISTEN``
(comma-separated), default ``tcp/127.0.0.1:7447``. In a container listen on
``tls/0.0.0.0:7447`` (secure, below) and publish the port on 127.0.0.1 only.

With ``--secrets DIR`` (or ``TANDEM_SECRETS``, a folder made by ``tandem certs``) the router
is secure: it listens on ``tls/`` endpoints with the certificate of its host (``--host`` or
``TANDEM_HOST``, default ``localhost``), requires every client's certificate from the same
CA, a user name and password, and applies the access control generated from
:func:`common.keys.grants` for the key root (``TANDEM_ROOT``); what it refuses is logged
(:mod:`common.security.denials`). Without it the router listens on loopback only, unless
``TANDEM_INSECURE=1`` (:func:`common.security.zenoh_config.check_plain`).

Across hosts (docs/architecture.md, "Placement") a router also connects to other routers:
``--connect`` (repeatable) or ``TANDEM_ROUTER_CONNECT`` (comma-separated). Secure, its
``--host`` is then its own name ``router.<host>`` (:func:`common.security.acl.router_user`):
its certificate's and the user it authenticates as there; and it trusts as relays the other
routers of the secrets folder (every ``router.*`` user of its password dictionary): each
router checks its own clients' acts, relays carry the rest.
"""

from __future__ import annotations

import argparse
import json
import os
import threading
from pathlib import Path

import zenoh

from common.bus import DEFAULT_ENDPOINT, tune_transmission
from common.keys import Keys, root_from_env
from common.logs import get_logger
from common.security import denials
from common.security.acl import router_user
from common.security.layout import Secrets
from common.security.zenoh_config import check_plain, secure_router
from common.stopping import StopSignals

DEFAULT_LISTEN = DEFAULT_ENDPOINT
"""Where the router listens by default: where every client connects by default."""


def relays(secrets: Secrets) -> tuple[str, ...]:
    """The routers' users in the secrets folder's password dictionary."""
    return tuple(n for n in secrets.logins() if n.startswith(router_user("")))


def router_config(
    listen: list[str],
    config_file: str | None = None,
    secrets: Secrets | None = None,
    host: str = "localhost",
    root: str | None = None,
    connect: list[str] | None = None,
) -> zenoh.Config:
    """The router's zenoh config; secure (TLS, passwords, access control) with ``secrets``;
    linked to the routers at ``connect``. Raises
    :class:`~common.security.zenoh_config.InsecureLink` for a plain link off the host."""
    connect = connect or []
    check_plain([*listen, *connect], secure=secrets is not None)
    conf = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    conf.insert_json5("mode", '"router"')
    tune_transmission(conf)
    conf.insert_json5("listen/endpoints", "[" + ", ".join(f'"{e}"' for e in listen) + "]")
    # Peers find the router by its endpoint, never by multicast on the host's network.
    conf.insert_json5("scouting/multicast/enabled", "false")
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(connect))
    if secrets is not None:
        user = host if host.startswith(router_user("")) else None
        secure_router(conf, secrets, host, Keys(root or root_from_env()), relays(secrets), user)
    return conf


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    parser = parser or argparse.ArgumentParser(prog="tandem router", description=__doc__)
    parser.add_argument(
        "--listen",
        action="append",
        help="endpoint to listen on (repeatable; default tcp/127.0.0.1:7447)",
    )
    parser.add_argument(
        "--connect",
        action="append",
        help="another router's endpoint to link with (repeatable; TANDEM_ROUTER_CONNECT)",
    )
    parser.add_argument("--config", help="zenoh JSON5 config file applied first")
    parser.add_argument(
        "--secrets",
        type=Path,
        default=os.environ.get("TANDEM_SECRETS") or None,
        help="folder made by `tandem certs`: TLS, passwords, access control (TANDEM_SECRETS)",
    )
    parser.add_argument(
        "--no-refusal-log",
        action="store_true",
        help="secure: do not read zenoh's log for refusals (common.security.denials)",
    )
    parser.add_argument(
        "--host",
        default=os.environ.get("TANDEM_HOST", "localhost"),
        help="whose certificate to listen with (TANDEM_HOST, default localhost)",
    )
    return parser


def run(args: argparse.Namespace) -> int:
    log = get_logger("router")
    listen = args.listen or [
        e.strip()
        for e in os.environ.get("TANDEM_ROUTER_LISTEN", DEFAULT_LISTEN).split(",")
        if e.strip()
    ]
    connect = args.connect or [
        e.strip() for e in os.environ.get("TANDEM_ROUTER_CONNECT", "").split(",") if e.strip()
    ]
    stop = threading.Event()
    StopSignals(stop, log).install()
    secrets = Secrets(args.secrets) if args.secrets else None
    conf = router_config(listen, args.config, secrets, args.host, connect=connect)
    if secrets is not None and not args.no_refusal_log:
        denials.capture(log)
    session = zenoh.open(conf)
    log.info(
        "router up",
        listen=",".join(listen),
        connect=",".join(connect) or "-",
        host=args.host,
        zid=str(session.zid()),
        security="tls+usrpwd+acl" if secrets else "none (loopback)",
    )
    stop.wait()
    session.close()
    log.info("router stopped")
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(build_parser().parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
