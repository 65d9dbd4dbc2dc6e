"""A full disk stops the recording with an error, never the run: a real 2 MiB tmpfs."""

from __future__ import annotations

import os
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from common import messages as m
from services.recorder.reading import read_run
from tests.conftest import PYTHON, ROOT, BusEnv, wait_for
from tests.test_recorder import start_recorder


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 2 MiB tmpfs mounted for the test (root only), unmounted after it."""
    mount = tmp_path / "small"
    mount.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    result = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mount)],
        capture_output=True,
        text=True,
    )
    if result.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {result.stderr.strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def _status(bus_env: BusEnv) -> m.Status | None:
    with bus_env.bus("asker") as bus:
        for _, payload, ok in bus.get(bus.keys.status("recorder"), timeout=3.0):
            if ok:
                return m.decode(payload, m.Status)
    return None


def test_a_full_disk_stops_the_recording_with_an_error_and_the_recorder_stays_up(
    bus_env: BusEnv, small_disk: Path
) -> None:
    out = small_disk / "runs"
    errors: list[m.Error] = []
    with bus_env.bus("watcher") as bus:
        bus.subscribe(bus.keys.error("recorder"), m.Error, lambda _k, e: errors.append(e), print)
        recorder = start_recorder(bus_env, out, "--flush-interval", "0.1")
        key = f"{bus_env.root}/robot/1/com_cmd"
        # Random-looking payloads do not compress: 2 MiB fill in a few seconds.
        filler = subprocess.Popen(
            [PYTHON, "-c", _FILLER, bus_env.endpoint, key],
            cwd=ROOT,
            env=bus_env.env,
            stdout=subprocess.DEVNULL,
        )
        try:
            wait_for(lambda: errors, timeout=60, what="the recorder's disk-full error")
            time.sleep(1.0)
            assert recorder.alive(), recorder.log()
            status = _status(bus_env)
            assert status is not None and status.state == "disk_full", status
            assert status.counters.get("lost", 0) > 0, status  # what it could not write
        finally:
            filler.kill()
            filler.wait()
    assert "disk full" in errors[0].reason
    assert "No space left on device" in errors[0].reason
    assert recorder.stop() == 1, recorder.log()
    log = recorder.log()
    assert "recording stopped: disk full" in log and "run incomplete" in log
    messages, contents = read_run(next(out.glob("*.mcap")))
    assert contents.truncated
    assert sum(1 for x in messages if x.key == key) > 10


_FILLER = """
import os, sys, time
from common import messages as m
from common.bus import Bus, BusConfig
from benchmarks.bus_load import com_cmd
with Bus(BusConfig(connect=(sys.argv[1],)), sender="filler") as bus:
    pub = bus.publisher(sys.argv[2], m.ComCmd)
    time.sleep(0.3)
    while True:
        body = m.encode(com_cmd(pub.header(time.time(), 0)))[:-1]
        pad = os.urandom(6000).hex().encode()
        bus.session.put(sys.argv[2], body + b', "pad": "' + pad + b'"}')
        time.sleep(0.002)
"""
