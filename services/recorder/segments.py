"""A run's file names: one ``<run>.mcap``, or segments ``<run>_000.mcap``, ``<run>_001.mcap``…

A recorder started with ``--split-s`` / ``--split-mb`` writes a run as segments, each a
complete MCAP once closed. Any one segment's path names the whole run:
:func:`segments_of` lists its segments in order, so readers take either form.
"""

from __future__ import annotations

import datetime as dt
import re
from pathlib import Path

_SEGMENT = re.compile(r"^(?P<run>.+)_(?P<index>\d{3,})\.mcap$")


def segment_path(run: Path, index: int) -> Path:
    """Segment ``index`` (0-based) of the run whose stem path is ``run`` (no suffix)."""
    return run.with_name(f"{run.name}_{index:03d}.mcap")


def new_run_stem(out_dir: Path, prefix: str = "run", segmented: bool = False) -> Path:
    """A run no earlier run has: ``<out>/<prefix>-YYYYmmdd-HHMMSS[-n]`` (no suffix)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    n = 0
    while True:
        stem = out_dir / (f"{prefix}-{stamp}" + (f"-{n}" if n else ""))
        first = segment_path(stem, 0) if segmented else stem.with_suffix(".mcap")
        if not first.exists():
            return stem
        n += 1


def segments_of(path: Path) -> list[Path]:
    """The files of the run ``path`` belongs to, in order (``[path]`` if not a segment)."""
    found = _SEGMENT.match(path.name)
    if found is None:
        return [path]
    run = found.group("run")
    indexed = []
    for candidate in path.parent.glob(f"{_glob_escape(run)}_*.mcap"):
        match = _SEGMENT.match(candidate.name)
        if match is not None and match.group("run") == run:
            indexed.append((int(match.group("index")), candidate))
    return [p for _, p in sorted(indexed)] or [path]


def _glob_escape(text: str) -> str:
    """``text`` with glob metacharacters made literal."""
    return re.sub(r"([*?\[])", r"[\1]", text)
