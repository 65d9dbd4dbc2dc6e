"""The edge of the ``tandem`` command: what a person sees when a subcommand fails.

A bad scenario file (:class:`~common.config.ConfigError`), a file that cannot be read
(:class:`OSError`), an argument that cannot be used or a router that cannot be reached is one
line on stderr, ``tandem <command>: error: …``, and a non-zero exit status: 2 for what the
person gave (arguments, files), 1 for the deployment (no router, for a tool's session or a
service's). Anything else is a bug and keeps its traceback. Output cut short by its reader
(``| head``) is no error; Ctrl-C is exit 130 without a traceback.
"""

from __future__ import annotations

import importlib.metadata
import os
import sys
from collections.abc import Callable

EXIT_USAGE = 2
EXIT_UNREACHABLE = 1
EXIT_INTERRUPTED = 130


def version() -> str:
    """The installed ``tandem`` distribution's version (``unknown`` if not installed)."""
    try:
        return importlib.metadata.version("tandem")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def run(name: str, main: Callable[[list[str]], int | None], argv: list[str]) -> int:
    """``main(argv)``'s exit status, with the person's mistakes reported in one line."""
    # Here, not at the top: ``tandem --help`` and ``--version`` load neither zenoh nor msgspec.
    from common.config import ConfigError
    from common.tools.connect import BadArgument, Unreachable

    try:
        return int(main(argv) or 0)
    except KeyboardInterrupt:  # Ctrl-C in a tool (services take SIGINT themselves)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader left (| head): nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (ConfigError, BadArgument) as exc:
        return _fail(name, str(exc), EXIT_USAGE)
    except OSError as exc:
        return _fail(name, f"{exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), EXIT_USAGE)
    except Unreachable as exc:
        return _fail(name, str(exc), EXIT_UNREACHABLE)
    except Exception as exc:
        if not _no_router(exc):
            raise
        from common.tools.connect import zenoh_reason

        return _fail(name, f"no router: {zenoh_reason(exc)}", EXIT_UNREACHABLE)


def _no_router(exc: Exception) -> bool:
    """A service's session that found no router (zenoh's ``ZError`` from ``zenoh.open``),
    told without importing zenoh here."""
    return type(exc).__name__ == "ZError" and str(exc).startswith("Unable to connect")


def _fail(name: str, message: str, status: int) -> int:
    first = message.strip().splitlines()[0] if message.strip() else "failed"
    print(f"tandem {name}: error: {first}", file=sys.stderr)
    return status
