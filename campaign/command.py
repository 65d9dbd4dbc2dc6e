"""``tandem campaign SPEC.toml``: sample trials, run them, write the table and the summary.

    tandem campaign SPEC.toml [--trials N] [--workers W] [--engine local|ray]
                              [--address ADDR] [--out DIR] [--seed S] [--no-plot]
    tandem campaign SPEC.toml --replay SEED [--out DIR] [-- UP_OPTIONS...]

Trials have the seeds 0 … N−1; ``--replay SEED`` runs that trial of the same spec and
campaign seed as a recorded deployment. Output (``--out``, default
``runs/campaign-<name>-<seed>``): ``trials.csv``, ``summary.json``, ``summary.md``,
``worst_margins.json`` (the 5 worst trials' per-tick ZMP margin) and the plots.
"""

from __future__ import annotations

import argparse
import contextlib
import heapq
import json
import math
import platform
import signal
import sys
import time
from pathlib import Path

from campaign import engines, plots, report
from campaign.progress import Progress
from campaign.spec import CampaignSpec, load_spec
from campaign.stats import summarize
from campaign.trial import TrialResult

JOURNAL = "trials.jsonl"
"""Each finished trial's row, one JSON line, appended as it arrives: a campaign that is killed
keeps its trials (``--resume`` runs only the missing ones)."""
WORST_KEPT = 5
"""Trials whose per-tick ZMP margin series is kept (the smallest minimum margins)."""


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="tandem campaign", description=__doc__.splitlines()[0])
    ap.add_argument("spec", type=Path, help="campaign spec (TOML, e.g. campaigns/standard.toml)")
    ap.add_argument("--trials", type=int, help="number of trials (default: the spec's)")
    ap.add_argument("--seed", type=int, help="campaign seed (default: the spec's)")
    ap.add_argument("--workers", type=int, default=1, help="local worker processes or Ray CPUs")
    ap.add_argument("--engine", choices=("local", "ray"), default="local")
    ap.add_argument("--address", help="Ray cluster address host:port (default: a local Ray)")
    ap.add_argument("--out", type=Path, help="output folder")
    ap.add_argument("--no-plot", action="store_true", help="skip the PNG figures")
    ap.add_argument("--replay", type=int, metavar="SEED", help="run one trial as a deployment")
    ap.add_argument(
        "--resume",
        action="store_true",
        help=f"keep the trials already in OUT/{JOURNAL} (a run that was stopped) and run the rest",
    )
    return ap


def min_margin(row: dict) -> float:
    """A row's smallest ZMP margin of both robots, m (+inf for a trial that never ran)."""
    m = min(
        float(row.get("zmp_margin_min_1", math.nan)), float(row.get("zmp_margin_min_2", math.nan))
    )
    return math.inf if math.isnan(m) else m


class Worst:
    """The :data:`WORST_KEPT` per-tick margin series of the smallest minimum margins so far;
    every other trial's series is dropped as it arrives."""

    def __init__(self) -> None:
        self._heap: list[tuple[float, int, list[float]]] = []
        """(−min margin, −seed, series): the root is the best of the kept."""

    def offer(self, result: TrialResult) -> None:
        if not result.margin_series:
            return
        item = (-min_margin(result.row), -int(result.row["trial_seed"]), result.margin_series)
        if len(self._heap) < WORST_KEPT:
            heapq.heappush(self._heap, item)
        elif item[:2] > self._heap[0][:2]:
            heapq.heapreplace(self._heap, item)

    def series(self) -> dict[int, list[float]]:
        return {-seed: s for _, seed, s in sorted(self._heap, reverse=True)}


def read_journal(path: Path) -> list[dict]:
    """The rows of a journal (a last line cut short by a kill is skipped)."""
    rows = []
    if path.exists():
        for line in path.read_text().splitlines():
            with contextlib.suppress(json.JSONDecodeError):
                rows.append(json.loads(line))
    return rows


def trial_results(
    spec: CampaignSpec,
    seed: int,
    seeds: list[int],
    engine: str,
    workers: int,
    address: str | None,
    journal: Path,
) -> tuple[list[dict], dict[int, list[float]]]:
    """Run the trials on an engine, the progress line as they come: the rows by trial seed,
    and the worst trials' margin series. An interrupt (SIGINT) ends the run early with the
    trials done so far (their seeds are in the rows; the summary counts only those)."""
    if engine == "ray":
        stream = engines.run_ray(spec, seed, seeds, address, workers)
    else:
        stream = engines.run_local(spec, seed, seeds, workers)
    progress = Progress(len(seeds))
    rows, worst = [], Worst()
    try:
        with journal.open("a") as log:
            for result in stream:
                row = result.row
                log.write(json.dumps(row) + "\n")
                log.flush()
                ok, first = bool(row["success"]), str(row["first_failure"])
                progress.update(ok, int(row["trial_seed"]), first)
                rows.append(row)
                worst.offer(result)
    except KeyboardInterrupt:  # Ctrl-C: the table and summary of the trials done so far
        print(f"\ncampaign: interrupted after {len(rows)} trials", file=sys.stderr)
        stream.close()
    return sorted(rows, key=lambda r: int(r["trial_seed"])), worst.series()


def write_outputs(
    out: Path,
    spec: CampaignSpec,
    seed: int,
    rows: list[dict],
    worst: dict[int, list[float]],
    meta: dict,
    plot: bool,
) -> dict:
    """Every output file of a campaign; returns the summary."""
    out.mkdir(parents=True, exist_ok=True)
    report.write_rows(out / report.TRIALS_CSV, rows)
    summary = {**summarize(rows), "spec": spec.name, "campaign_seed": seed, **meta}
    header = f"Campaign `{spec.name}`, campaign seed {seed}, {len(rows)} trials.\n"
    report.write_summary(out, summary, header)
    (out / "worst_margins.json").write_text(json.dumps({str(k): v for k, v in worst.items()}))
    if plot and rows:
        plots.plot_success(rows, out / "success_by_parameter.png")
        if worst:
            plots.plot_worst_margins(worst, 1.0 / 60.0, out / "worst_zmp_margins.png")
    return summary


def run(args: argparse.Namespace, up_args: list[str] | None = None) -> int:
    """Run the campaign (or, with ``--replay``, one trial as a deployment with ``up_args``
    passed on to ``tandem up``)."""
    spec = load_spec(args.spec)
    seed = spec.seed if args.seed is None else args.seed
    out = args.out or Path("runs") / f"campaign-{spec.name}-{seed}"
    if args.replay is not None:
        from campaign.replay import replay

        return replay(spec, seed, args.replay, out, up_args or [])
    n = spec.trials if args.trials is None else args.trials
    out.mkdir(parents=True, exist_ok=True)
    journal = out / JOURNAL
    journaled = read_journal(journal) if args.resume else []
    kept = [r for r in journaled if r["campaign_seed"] == seed and int(r["trial_seed"]) < n]
    if not args.resume:
        journal.unlink(missing_ok=True)
    done = {int(r["trial_seed"]) for r in kept}
    todo = [s for s in range(n) if s not in done]
    t0 = time.monotonic()
    new, worst = trial_results(spec, seed, todo, args.engine, args.workers, args.address, journal)
    wall = time.monotonic() - t0
    rows = sorted([*kept, *new], key=lambda r: int(r["trial_seed"]))
    n = len(rows)
    meta = {
        "engine": args.engine,
        "workers": args.workers,
        "wall_s": wall,
        "trials_per_hour": 3600.0 * len(new) / wall if wall > 0 else math.nan,
        "resumed_trials": len(kept),
        "python": platform.python_version(),
    }
    summary = write_outputs(out, spec, seed, rows, worst, meta, not args.no_plot)
    lo, hi = summary["wilson_95"]
    print(
        f"campaign {spec.name}: {summary['successes']}/{n} succeeded "
        f"({100 * summary['success_rate']:.1f} %, 95 % CI {100 * lo:.1f}–{100 * hi:.1f} %) "
        f"in {wall:.0f} s; {out}"
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    # Ctrl-C set explicitly: a script's background job starts with SIGINT ignored, and
    # Python keeps an ignored SIGINT ignored.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    args = list(sys.argv[1:] if argv is None else argv)
    up_args: list[str] = []
    if "--" in args:  # everything after -- goes to tandem up (with --replay)
        cut = args.index("--")
        args, up_args = args[:cut], args[cut + 1 :]
    return run(build_parser().parse_args(args), up_args)


if __name__ == "__main__":
    raise SystemExit(main())
