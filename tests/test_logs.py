"""Structured logs (common/logs.py)."""

from __future__ import annotations

import contextlib
import io
import os

from common.logs import Logger


def test_a_log_line_is_logfmt_with_the_service_and_fields() -> None:
    stream = io.StringIO()
    Logger("planner", stream).info("path found", cost=1.5, note="two words")
    line = stream.getvalue()
    assert "level=info service=planner" in line
    assert 'msg="path found" cost=1.5 note="two words"' in line


def test_logging_into_a_pipe_whose_reader_is_gone_does_not_raise() -> None:
    """A killed launcher leaves its services' stdout a broken pipe; their stop logs into it.
    The recorder's clean stop used to die there, its MCAP unfinished."""
    read_end, write_end = os.pipe()
    os.close(read_end)
    stream = os.fdopen(write_end, "w")
    log = Logger("recorder", stream)
    log.info("stopping", reason="signal 15")
    log.info("service stopped")
    with contextlib.suppress(BrokenPipeError):  # what is still buffered cannot go anywhere
        stream.close()


def test_a_log_call_nested_in_a_log_call_on_the_same_thread_does_not_deadlock() -> None:
    """A signal handler that logs can interrupt its own thread inside Logger.log."""
    import threading

    lines: list[str] = []

    class Reentrant(io.StringIO):
        def write(self, text: str) -> int:
            if not lines:  # the "signal handler": log again while this write holds the lock
                lines.append("outer")
                inner.info("stopping", reason="signal 15")
            lines.append(text)
            return len(text)

    inner = Logger("nested", Reentrant())
    done = threading.Event()
    worker = threading.Thread(target=lambda: (inner.info("tick"), done.set()), daemon=True)
    worker.start()
    assert done.wait(5.0), "a nested log call deadlocked"
    assert any("msg=stopping" in text for text in lines)
    assert any("msg=tick" in text for text in lines)
