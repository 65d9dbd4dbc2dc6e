"""Security for a deployment on one host (``tandem up --secure``): a fresh secrets folder per
run, in a temporary folder of its own, removed at the end; nothing to set up."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from common.security.certs import generate
from common.security.layout import Secrets


def fresh_secrets() -> Secrets:
    """A new CA, the ``localhost`` certificate and every bus user's password, in a new
    temporary folder (0700) that only this run knows; :func:`discard` removes it."""
    return generate(Path(tempfile.mkdtemp(prefix="tandem-secrets-")))


def discard(secrets: Secrets) -> None:
    shutil.rmtree(secrets.root, ignore_errors=True)
