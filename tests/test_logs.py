"""Structured logs (common/logs.py)."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from pathlib import Path

from common.logs import Logger
from tests.conftest import ROOT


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


def test_with_tandem_log_file_each_line_and_an_uncaught_traceback_reach_the_file(
    tmp_path: Path,
) -> None:
    """The process appends to the file itself: nothing depends on who reads its stderr."""
    log_file = tmp_path / "run.log"
    code = (
        "import threading\n"
        "from common.logs import get_logger\n"
        "get_logger('planner').info('planned', steps=3)\n"
        "t = threading.Thread(target=lambda: 1 / 0, name='writer'); t.start(); t.join()\n"
        "raise ValueError('last words')\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        env={**os.environ, "TANDEM_LOG_FILE": str(log_file)},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        timeout=60,
    )
    assert result.returncode == 1
    lines = log_file.read_text().splitlines()
    assert "service=planner msg=planned steps=3" in lines[0]
    assert "thread=writer" in lines[1] and "ZeroDivisionError" in lines[1]
    assert 'msg="uncaught exception"' in lines[2] and "ValueError: last words" in lines[2]
