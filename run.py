#!/usr/bin/env python3
"""Set-up and entry point for a fresh machine: needs only python3 (≥ 3.11).

    python3 run.py up      # the main job: a full recorded transport run, default scenario
    python3 run.py test    # the default test suite
    python3 run.py test -m slow      # the slow suites (CI runs them too)
    python3 run.py tandem <args>     # any tandem command inside the environment

Each command first makes ``.venv`` if it is missing and installs the project into it (again
whenever pyproject.toml changes). Package sources are pip's own configuration on this
machine (pip.conf, PIP_* variables): nothing here names an index.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

HERE = Path(__file__).resolve().parent
VENV = HERE / ".venv"
BIN = VENV / "bin"
STAMP = VENV / ".tandem-installed"


def ensure_env() -> None:
    if sys.version_info < (3, 11):  # noqa: UP036 — this file runs on any python3 first
        sys.exit(f"tandem needs Python >= 3.11, this is {sys.version.split()[0]}")
    if not (BIN / "python").exists():
        print("run.py: creating .venv", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
    digest = hashlib.sha256((HERE / "pyproject.toml").read_bytes()).hexdigest()
    if STAMP.exists() and STAMP.read_text() == digest:
        return
    print("run.py: installing tandem and its dependencies into .venv", flush=True)
    pip = [str(BIN / "python"), "-m", "pip", "install", "--disable-pip-version-check", "-q"]
    subprocess.run([*pip, "--upgrade", "pip"], check=True)
    subprocess.run([*pip, "-e", f"{HERE}[dev,g1]"], check=True)
    STAMP.write_text(digest)


def main(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0
    command, rest = argv[0], argv[1:]
    ensure_env()
    os.chdir(HERE)
    if command == "up":
        args = [str(BIN / "tandem"), "up", "--exit-on-goal", *rest]
    elif command == "test":
        args = [str(BIN / "python"), "-m", "pytest", *(rest or ["-m", "not slow and not docker"])]
    elif command == "tandem":
        args = [str(BIN / "tandem"), *rest]
    else:
        print(f"run.py: unknown command {command!r}\n{__doc__}", file=sys.stderr)
        return 2
    return subprocess.call(args)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
