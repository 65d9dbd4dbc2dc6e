"""``tandem certs DIR [--host NAME[=ALT,...]]...``: make a secrets folder
(:func:`common.security.certs.generate`) and the zenoh CLI's config for the operator in it,
``DIR/operator.json5`` (``zenoh --config DIR/operator.json5 put -k …``).

For real hosts of a placement: ``tandem certs secrets --placement FILE`` (every host's and
router's certificate at the file's addresses, every router's password:
:mod:`common.security.placed`), and each host's share in ``secrets/per-host/<host>``
(:func:`~common.security.placed.split_by_host`): copy that to the host, and keep the whole
folder, which holds the CA's key, off the hosts. For docker compose, whose hosts are Docker
networks and whose routers' addresses are their container names (``placements/compose.toml``),
the operator's CLI on the Docker host reaching the central router where compose publishes
it: ``tandem certs secrets --placement placements/compose.toml --endpoint
tls/127.0.0.1:7447``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from common.placement import load_placement
from common.security.certs import generate
from common.security.placed import OPERATOR_HOST, generate_for, real_addresses, split_by_host
from common.security.zenoh_config import write_cli_config


def _host(text: str) -> tuple[str, tuple[str, ...]]:
    """``NAME`` or ``NAME=ALT,ALT`` (the DNS names and IPs the host answers to)."""
    name, _, alts = text.partition("=")
    return name, tuple(a for a in alts.split(",") if a) or (name,)


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    parser = parser or argparse.ArgumentParser(prog="tandem certs", description=__doc__)
    parser.add_argument("folder", type=Path, help="where to write (must hold no CA yet)")
    parser.add_argument(
        "--host",
        action="append",
        type=_host,
        metavar="NAME[=ALT,...]",
        help="a host's certificate, answering to ALTs (DNS names, IPs); repeatable; "
        "default localhost=localhost,127.0.0.1,::1",
    )
    parser.add_argument(
        "--placement",
        type=Path,
        help="the certificates and passwords of this placement's real hosts (their addresses)",
    )
    parser.add_argument(
        "--endpoint",
        help="the router's endpoint in the operator's CLI config (default tls/127.0.0.1:7447;"
        " with --placement, the operator host's router)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.placement:
        placement = load_placement(args.placement)
        try:
            addresses = real_addresses(placement, str(args.placement))
        except ValueError as exc:
            raise SystemExit(f"tandem certs: {exc}") from None
        out = generate_for(args.folder, placement, addresses)
        operator = addresses(placement.operator)[0]
        endpoint = args.endpoint or f"tls/{operator}:{placement.port}"
        cli = write_cli_config(out, endpoint, OPERATOR_HOST)
        shares = split_by_host(out, placement)
        write_cli_config(shares[placement.operator], endpoint, OPERATOR_HOST)
        for host, share in shares.items():
            print(f"{host}: {share.root} (copy it to the host)")
    else:
        hosts = dict(args.host) if args.host else None
        out = generate(args.folder, hosts)
        endpoint = args.endpoint or "tls/127.0.0.1:7447"
        cli = write_cli_config(out, endpoint, next(iter(hosts)) if hosts else "localhost")
    names = sorted(p.stem for p in (out.root / "hosts").glob("*.pem"))
    users = sorted(p.name.removesuffix(".password") for p in (out.root / "users").iterdir())
    print(f"CA {out.ca}; hosts: {', '.join(names)}; users: {', '.join(users)}")
    print(f"zenoh CLI as the operator: zenoh --config {cli} ...")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
