"""The campaign's progress line on stderr: trials done / total, successes, rate, ETA."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """Rewrites one line on a terminal; writes one line per trial elsewhere (logs, CI)."""

    def __init__(self, total: int, stream: TextIO = sys.stderr) -> None:
        self.total = total
        self.done = 0
        self.successes = 0
        self.stream = stream
        self.t0 = time.monotonic()

    def update(self, success: bool, seed: int, first_failure: str = "") -> None:
        self.done += 1
        self.successes += success
        elapsed = time.monotonic() - self.t0
        eta = elapsed / self.done * (self.total - self.done)
        what = "ok" if success else first_failure
        line = (
            f"campaign: {self.done}/{self.total} done, {self.successes} ok "
            f"({100.0 * self.successes / self.done:.1f} %), ETA {eta:.0f} s "
            f"[trial {seed}: {what}]"
        )
        tty = self.stream.isatty()
        self.stream.write(("\r" + line + "\033[K") if tty else line + "\n")
        if tty and self.done == self.total:
            self.stream.write("\n")
        self.stream.flush()
