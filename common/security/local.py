"""Security for ``tandem up``: ``--secure`` makes a fresh secrets folder per run, in a
temporary folder of its own, removed at the end (nothing to set up); ``--secrets DIR`` uses
a folder made by ``tandem certs``. Either way every link is mutual TLS, every service has its
own password, the router applies the access control generated from ``common/keys.py``, and
the launcher prints the zenoh CLI's config for the operator."""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

from common.keys import OPERATOR
from common.security.certs import generate
from common.security.layout import Secrets
from common.security.zenoh_config import write_cli_config


def fresh_secrets() -> Secrets:
    """A new CA, the ``localhost`` certificate and every bus user's password, in a new
    temporary folder (0700) that only this run knows; :func:`discard` removes it."""
    return generate(Path(tempfile.mkdtemp(prefix="tandem-secrets-")))


def discard(secrets: Secrets) -> None:
    shutil.rmtree(secrets.root, ignore_errors=True)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``--secure`` and ``--secrets DIR`` (``tandem up``)."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--secure", action="store_true", help="mutual TLS + passwords + ACL")
    group.add_argument("--secrets", type=Path, help="--secure with a `tandem certs` folder")


def for_run(args: argparse.Namespace) -> Secrets | None:
    """The run's secrets: the folder given, a fresh one for ``--secure``, else None."""
    if args.secrets:
        return Secrets(args.secrets)
    return fresh_secrets() if args.secure else None


def env(secrets: Secrets | None) -> dict[str, str]:
    """What the services' environment gets (``TANDEM_SECRETS``, or nothing)."""
    return {"TANDEM_SECRETS": str(secrets.root)} if secrets else {}


def announce(secrets: Secrets, endpoint: str) -> str:
    """Writes the operator's CLI config; the line that tells the person where it is. A host's
    share of a placement's secrets without the operator's password gets no CLI config."""
    if not secrets.password_file(OPERATOR).exists():
        return "secure: mutual TLS, passwords, access control (no operator CLI on this host)"
    cli = write_cli_config(secrets, endpoint)
    return f"secure: mutual TLS, passwords, access control; CLI: zenoh --config {cli}"


def finish(secrets: Secrets | None, args: argparse.Namespace) -> None:
    """At the run's end: a fresh folder is removed, a given one kept."""
    if secrets is not None and not args.secrets:
        discard(secrets)
