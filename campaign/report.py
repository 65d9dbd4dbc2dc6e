"""A campaign's files: ``trials.csv`` (one row per trial), ``summary.json``, ``summary.md``.

CSV because Parquet needs pyarrow, which tandem does not depend on. Floats are written in
``repr`` form, so a table read back gives the same numbers bit for bit.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from campaign.outcome import FAILURE_CLASSES

TRIALS_CSV = "trials.csv"
SUMMARY_JSON = "summary.json"
SUMMARY_MD = "summary.md"

DESCRIPTIONS = {
    "goal_missed": "table not within planner.goal_tolerance_xy/_yaw of the goal at the end",
    "zmp_out_of_support": "measured ZMP outside the support polygon on > 1 % of a robot's ticks",
    "collision": "a robot or the table touched an obstacle",
    "arm_range_exceeded": "CoM distance − L beyond ± 2 arm.hand_range (both arms' reach)",
    "fsm_stuck": "a robot's FSM not back in state 1 at the end",
    "exception": "the trial raised (or no plannable room was drawn)",
}


def _cell(value: object) -> str:
    return repr(value) if isinstance(value, float) else str(value)


def write_rows(path: Path, rows: list[dict]) -> None:
    """Rows (same keys, or a subset for rows that never ran) as CSV, header first."""
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, restval="")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _cell(v) for k, v in row.items()})


def _parse(text: str) -> float | int | str:
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def read_rows(path: Path) -> list[dict]:
    """``trials.csv`` back as rows: numbers as int or float, the rest as text."""
    with path.open(newline="") as f:
        return [{k: _parse(v) for k, v in row.items()} for row in csv.DictReader(f)]


def _pct(x: float) -> str:
    return "n/a" if math.isnan(x) else f"{100 * x:.1f} %"


def summary_markdown(summary: dict, header: str = "") -> str:
    """The summary as a Markdown table (success rate with its interval, then the classes)."""
    lo, hi = summary["wilson_95"]
    lines = [header] if header else []
    lines += [
        f"**Success: {summary['successes']} / {summary['trials']} = "
        f"{_pct(summary['success_rate'])}** (95 % Wilson interval {_pct(lo)} – {_pct(hi)})",
        "",
        "| failure class | trials | first class of | seeds | meaning |",
        "|---|---|---|---|---|",
    ]
    for name in FAILURE_CLASSES:
        c = summary["failures"][name]
        seeds = ", ".join(str(s) for s in c["seeds"]) or "–"
        lines.append(f"| {name} | {c['count']} | {c['first']} | {seeds} | {DESCRIPTIONS[name]} |")
    return "\n".join(lines) + "\n"


def write_summary(out: Path, summary: dict, header: str = "") -> None:
    (out / SUMMARY_JSON).write_text(json.dumps(summary, indent=2) + "\n")
    (out / SUMMARY_MD).write_text(summary_markdown(summary, header))
