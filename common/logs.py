"""Structured logs: one logfmt line per event on stderr (``t=… level=… service=… msg=… k=v``).

Readable by a person in ``tandem up``'s prefixed output and parseable by a machine.

With ``TANDEM_LOG_FILE`` set (``tandem up`` sets it to ``<out>/<run>.log``), every line is
also appended to that file by the process itself, one ``write`` per line on an ``O_APPEND``
descriptor: the lines of every process of a run interleave whole, and a service's last
lines are on disk even when whoever reads its stderr (the launcher) is gone. An uncaught
exception's traceback (main thread or any other) goes there too, as one logfmt line.

A :class:`Logger` may also hand each line to a ``sink`` (a service's runtime publishes it on
``<root>/<service>/log``, where the recorder takes it); a sink that fails is ignored, and a
line logged while the sink runs (from the sink itself, or a signal handler) is not handed to
it again.
"""

from __future__ import annotations

import os
import sys
import threading
import time
import traceback
from collections.abc import Callable
from typing import TextIO

_LOCK = threading.RLock()
"""One line at a time from every thread. Reentrant: a signal handler runs on the main thread
between two bytecodes, possibly while that thread is inside :meth:`Logger.log`, and a handler
that logs must not wait for a lock its own thread holds."""
_LEVELS = {"debug": 10, "info": 20, "warning": 30, "error": 40}
LOG_FILE_ENV = "TANDEM_LOG_FILE"
_file_fd: int | None = None
_file_path = ""


def to_file(line: str) -> None:
    """Append ``line`` (no newline) to ``$TANDEM_LOG_FILE`` if set; never raises, takes no
    lock (the stop watchdog calls it when the log lock may be what holds the process)."""
    global _file_fd, _file_path
    path = os.environ.get(LOG_FILE_ENV, "")
    if not path:
        return
    try:
        if _file_fd is None or path != _file_path:
            _file_fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
            _file_path = path
        os.write(_file_fd, (line + "\n").encode())
    except OSError:
        pass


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
            to_file(line)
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


def _tee_uncaught(service: str) -> None:
    """Uncaught exceptions also to ``$TANDEM_LOG_FILE`` (once per process)."""
    if getattr(sys.excepthook, "tandem_tee", False):
        return
    logger = Logger(service)
    previous, previous_thread = sys.excepthook, threading.excepthook

    def hook(kind: type[BaseException], exc: BaseException, tb: object) -> None:
        trace = "".join(traceback.format_exception(kind, exc, tb))  # type: ignore[arg-type]
        to_file(logger.format("error", "uncaught exception", trace=trace))
        previous(kind, exc, tb)  # type: ignore[arg-type]

    def thread_hook(args: threading.ExceptHookArgs) -> None:
        trace = "".join(
            traceback.format_exception(args.exc_type, args.exc_value, args.exc_traceback)
        )
        thread = args.thread.name if args.thread is not None else "?"
        to_file(logger.format("error", "uncaught exception", thread=thread, trace=trace))
        previous_thread(args)

    hook.tandem_tee = True  # type: ignore[attr-defined]
    sys.excepthook = hook
    threading.excepthook = thread_hook


def get_logger(service: str) -> Logger:
    if os.environ.get(LOG_FILE_ENV):
        _tee_uncaught(service)
    return Logger(service, level=os.environ.get("TANDEM_LOG_LEVEL", "info"))
