"""``tandem up`` as a process: how it stops."""

from __future__ import annotations

import re
import signal
from pathlib import Path

from common.net import port_open
from services.recorder.analysis import analyse
from tests.conftest import wait_for
from tests.deployment import Launched


def test_ctrl_c_stops_every_service_cleanly_even_when_started_as_a_background_job(
    tmp_path: Path,
) -> None:
    """A background job of a script starts with SIGINT ignored, and Python keeps an inherited
    SIG_IGN: the launcher sets its own SIGINT handler, so Ctrl-C still stops the run."""
    run = Launched(tmp_path, ["--no-goal"], prefix="ctrlc", sigint_ignored=True)
    try:
        _wait_up(run)
        run.proc.send_signal(signal.SIGINT)
        status = run.wait(90)
    finally:
        run.close()
    log = run.log()
    assert status == 0, log[-3000:]
    assert "Ctrl-C: stopping every service" in log
    codes = dict(re.findall(r"(\S+)=(-?\d+)", log.split("exit status: ")[-1].splitlines()[0]))
    assert len(codes) == 7 and set(codes.values()) == {"0"}, codes  # each stopped on SIGINT
    report = analyse(run.mcap())
    assert report.lost == 0 and not report.truncated


def test_no_service_outlives_a_killed_launcher_and_the_record_is_whole(tmp_path: Path) -> None:
    """``kill -9`` of the launcher: each service gets SIGTERM from the kernel and stops as on
    Ctrl-C, so none ticks on with nothing left to stop it."""
    run = Launched(tmp_path, ["--no-goal", "--progress-every", "0.2"], prefix="orphan")
    try:
        _wait_up(run)
        wait_for(  # the run has ticked, so the record has something to hold
            lambda: re.search(r"tick [1-9]", run.log()) is not None,
            timeout=60,
            what="the first ticks",
        )
        pids = [int(p) for p in re.findall(r" is up \(pid (\d+)\)", run.log())]
        assert len(pids) == 7, run.log()[-3000:]
        run.proc.kill()
        run.proc.wait(10)
        port = int(run.endpoint.rsplit(":", 1)[1])
        try:
            wait_for(
                lambda: not any(_running(pid) for pid in pids) and not port_open(port),
                timeout=60,
                interval=0.2,
                what="every service and the router to stop",
            )
        except AssertionError as exc:
            survivors = [_describe(pid) for pid in pids if _running(pid)]
            raise AssertionError(
                f"{exc}; still running: {survivors}, port {port} open: {port_open(port)}"
            ) from None
    finally:
        run.close()
    (mcap,) = run.out.glob("*.mcap")
    report = analyse(mcap)
    assert not report.truncated, "the recorder did not finish its file"
    assert report.ticks > 0, "nothing recorded"


def _wait_up(run: Launched) -> None:
    """Until the launcher has started every service (it logs the simulator last)."""
    wait_for(
        lambda: "simulator is up" in run.log() or run.proc.poll() is not None,
        timeout=180,
        what="every service up",
    )
    assert run.proc.poll() is None, run.log()[-3000:]


def _describe(pid: int) -> str:
    """A process's command line and, per thread, its state and kernel wait channel."""
    proc = Path(f"/proc/{pid}")
    try:
        argv = proc.joinpath("cmdline").read_bytes().replace(b"\0", b" ").decode().strip()
        threads = [
            f"{t.joinpath('comm').read_text().strip()}:"
            f"{t.joinpath('stat').read_text().rsplit(')', 1)[1].split()[0]}:"
            f"{t.joinpath('wchan').read_text().strip()}"
            for t in sorted(proc.joinpath("task").iterdir())
        ]
    except OSError:
        return f"{pid} (gone)"
    return f"{pid} {argv} threads={threads}"


def _running(pid: int) -> bool:
    """Not yet reaped counts as stopped: a zombie whose parent (the launcher) is gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False
