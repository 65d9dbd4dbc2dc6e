"""Structured logs: one logfmt line per event on stderr (``t=… level=… service=… msg=… k=v``).

Readable by a person in ``tandem up``'s prefixed output and parseable by a machine. A
:class:`Logger` may also hand each line to a ``sink`` (a service's runtime publishes it on
``<root>/<service>/log``, where the recorder takes it); a sink that fails is ignored, and
a line logged while the sink runs (from the sink itself, or a signal handler) is not
handed to it again.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from typing import TextIO

_LOCK = threading.RLock()
"""One line at a time from every thread. Reentrant: a signal handler runs on the main thread
between two bytecodes, possibly while that thread is inside :meth:`Logger.log`, and a handler
that logs must not wait for a lock its own thread holds."""
_LEVELS = {"debug": 10, "info": 20, "warning": 30, "error": 40}


def _quote(value: object) -> str:
    text = str(value)
    if text == "" or any(c in text for c in ' ="\n'):
        text = '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    return text


class Logger:
    """Minimal structured logger bound to a service name."""

    def __init__(self, service: str, stream: TextIO | None = None, level: str = "info") -> None:
        self.service = service
        self._stream = stream
        self.level = _LEVELS[level]
        self.sink: Callable[[str, str], None] | None = None
        """Called with (level, line) after each line is written; must not block."""
        self._in_sink = threading.local()

    def format(self, level: str, msg: str, **fields: object) -> str:
        """One logfmt line, without its newline."""
        parts = [
            f"t={time.strftime('%H:%M:%S')}.{int(time.time() * 1000) % 1000:03d}",
            f"level={level}",
            f"service={self.service}",
            f"msg={_quote(msg)}",
        ]
        parts += [f"{k}={_quote(v)}" for k, v in fields.items()]
        return " ".join(parts)

    def log(self, level: str, msg: str, **fields: object) -> None:
        if _LEVELS[level] < self.level:
            return
        line = self.format(level, msg, **fields)
        with _LOCK:
            stream = self._stream or sys.stderr
            try:
                stream.write(line + "\n")
                stream.flush()
            except (OSError, ValueError):
                # Its reader is gone (the pipe of a killed launcher) or the stream closed: a
                # log line nobody can read must not stop the service, nor its clean stop.
                pass
        sink = self.sink
        if sink is not None and not getattr(self._in_sink, "busy", False):
            self._in_sink.busy = True
            try:
                sink(level, line)
            except Exception:  # the bus may be closing: the line is on stderr anyway
                pass
            finally:
                self._in_sink.busy = False

    def debug(self, msg: str, **fields: object) -> None:
        self.log("debug", msg, **fields)

    def info(self, msg: str, **fields: object) -> None:
        self.log("info", msg, **fields)

    def warning(self, msg: str, **fields: object) -> None:
        self.log("warning", msg, **fields)

    def error(self, msg: str, **fields: object) -> None:
        self.log("error", msg, **fields)


def get_logger(service: str) -> Logger:
    import os

    return Logger(service, level=os.environ.get("TANDEM_LOG_LEVEL", "info"))
