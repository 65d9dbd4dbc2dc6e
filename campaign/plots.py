"""A campaign's figures: success against each sampled parameter, and the worst trials' ZMP
margin over time (matplotlib, Agg; PNG files in the output folder)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

PARAMETERS = (
    ("route_m", "route length, m"),
    ("turn_rad", "goal turn, rad"),
    ("plan_s", "plan duration, s"),
    ("obstacles", "obstacles"),
    ("payload_kg", "payload, kg"),
    ("table_mass_kg", "table mass, kg"),
    ("table_length_m", "table length, m"),
    ("slip_max_m", "largest slip, m"),
    ("push_max_n", "largest push, N"),
    ("dropout_max_ticks", "longest dropout, ticks"),
)
"""Row columns plotted against success, with their axis labels."""
BINS = 5


def plot_success(rows: list[dict], path: Path) -> None:
    """Success rate per bin (equal-width, 5 bins) of each sampled parameter, with counts."""
    cols = 5
    fig, axes = plt.subplots(2, cols, figsize=(3.2 * cols, 6.0), sharey=True)
    for ax, (name, label) in zip(axes.flat, PARAMETERS, strict=True):
        pairs = [(float(r[name]), int(r["success"])) for r in rows if r.get(name, "") != ""]
        ax.set_xlabel(label)
        if not pairs:
            continue
        x, ok = np.array(pairs).T
        lo, hi = float(x.min()), float(x.max())
        edges = np.linspace(lo, hi if hi > lo else lo + 1.0, BINS + 1)
        which = np.clip(np.digitize(x, edges) - 1, 0, BINS - 1)
        centres = 0.5 * (edges[:-1] + edges[1:])
        for b in range(BINS):
            n = int((which == b).sum())
            if n:
                rate = float(ok[which == b].mean())
                ax.bar(centres[b], rate, width=0.9 * (edges[1] - edges[0]), color="tab:blue")
                ax.text(centres[b], rate + 0.02, str(n), ha="center", fontsize=7)
        ax.set_ylim(0.0, 1.1)
    for ax in axes[:, 0]:
        ax.set_ylabel("success rate (n per bar)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_worst_margins(worst: dict[int, list[float]], dt: float, path: Path) -> None:
    """Per-tick smallest ZMP margin of both robots, m, over sim time, for the worst trials."""
    fig, ax = plt.subplots(figsize=(9.0, 4.0))
    for seed, series in sorted(worst.items()):
        y = np.array([v if math.isfinite(v) else np.nan for v in series])
        ax.plot(np.arange(len(y)) * dt, y, lw=0.7, label=f"trial {seed} (min {np.nanmin(y):.3f} m)")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("sim time, s")
    ax.set_ylabel("min ZMP margin of both robots, m")
    ax.set_title("worst trials by minimum ZMP margin (< 0: ZMP outside the support polygon)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
