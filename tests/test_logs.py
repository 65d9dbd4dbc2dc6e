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
