"""A stalled recorder never stalls the lockstep: the real deployment, its recorder SIGSTOPped.

Publishers drop rather than block towards a receiver whose queue is full (docs/architecture.md,
"The bus layer"); the recorder counts what it missed from the sources' sequence numbers. The
run is recorded in segments (``tandem up --split-s``), read back as one run.
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

from common import messages as m
from services.recorder.analysis import analyse
from tests.conftest import wait_for
from tests.deployment import Launched

STALL_S = 12.0
"""How long the recorder stays stopped, s (over twice zenoh's 5 s blocking wait)."""
MAX_GAP_S = 2.0
"""Longest wall time allowed without a new tick, s (a healthy tick takes well under 0.3 s)."""


def _longest_gap(tick, seconds: float) -> tuple[float, int]:
    """Longest wall time without a new tick over ``seconds``, and the ticks made."""
    start = last_change = time.monotonic()
    first = last = tick()
    longest = 0.0
    while (now := time.monotonic()) - start < seconds:
        k = tick()
        if k != last:
            longest = max(longest, now - last_change)
            last, last_change = k, now
        time.sleep(0.02)
    return max(longest, time.monotonic() - last_change), last - first


def test_a_stopped_recorder_does_not_stop_the_lockstep_tick_and_counts_what_it_missed(
    tmp_path: Path,
) -> None:
    run = Launched(tmp_path, ["--no-goal", "--timeout", "240", "--split-s", "4"])
    try:
        run.connect()
        clock = run.key("sim/clock")
        run.keep(clock, m.Clock)

        def tick() -> int:
            msg = run.latest(clock)
            return msg.header.tick if msg is not None else 0

        wait_for(lambda: tick() > 30, timeout=180, what="30 lockstep ticks")
        recorder = run.pid_of("recorder")
        os.kill(recorder, signal.SIGSTOP)
        try:
            gap, ticks = _longest_gap(tick, STALL_S)
        finally:
            os.kill(recorder, signal.SIGCONT)
        assert gap < MAX_GAP_S and ticks > 100, f"{ticks} ticks, {gap:.2f} s without one"
        time.sleep(1.0)
    finally:
        run.close()  # Ctrl-C: the recorder finishes its file
    assert run.proc.returncode == 0, run.log()[-3000:]
    segments = sorted(run.out.glob("*_[0-9][0-9][0-9].mcap"))
    assert len(segments) >= 2, (segments, run.log()[-2000:])
    report = analyse(run.mcap())
    assert report.lost is not None and report.lost > 0, report.lines()
    assert "lost=0" not in run.log()
