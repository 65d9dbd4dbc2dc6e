"""Campaign throughput: trials per hour with 1 and 2 local workers and on a local Ray.

    python -m benchmarks.bench_campaign [--quick] [--trials N] [--spec FILE]

The same N trials (campaign seed 0, the smoke spec's short walks by default) run three
times in one run: the local engine with 1 worker (in this process), with 2 worker
processes, and as Ray tasks on a local Ray instance of 2 CPUs. Wall time counts everything
a user waits for (worker spawn, Ray start-up), so with short trials it includes the
engines' fixed costs. Printed: trials per hour of each, the 2-worker scaling ratio
(2 workers / 1 worker) and Ray's throughput as a ratio to the local engine with 2 workers;
the rows of the three runs must be identical (the campaign's determinism).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from benchmarks.machine import machine_summary
from campaign import engines
from campaign.spec import CAMPAIGN_DIR, load_spec
from campaign.trial import TrialResult


def _timed(results: list[TrialResult], t0: float) -> tuple[list[dict], float]:
    rows = sorted((r.row for r in results), key=lambda r: int(r["trial_seed"]))
    return rows, time.monotonic() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="4 trials")
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--spec", type=Path, default=CAMPAIGN_DIR / "smoke.toml")
    ap.add_argument("--no-ray", action="store_true", help="skip the Ray engine")
    args = ap.parse_args(argv)
    n = 4 if args.quick else args.trials
    spec = load_spec(args.spec)
    seeds = list(range(n))

    runs: dict[str, tuple[list[dict], float]] = {}
    t0 = time.monotonic()
    runs["local, 1 worker"] = _timed(list(engines.run_local(spec, 0, seeds, 1)), t0)
    t0 = time.monotonic()
    runs["local, 2 workers"] = _timed(list(engines.run_local(spec, 0, seeds, 2)), t0)
    if not args.no_ray:
        t0 = time.monotonic()
        runs["ray (local), 2 CPUs"] = _timed(list(engines.run_ray(spec, 0, seeds, None, 2)), t0)

    print(machine_summary())
    mean_ticks = sum(int(r["ticks"]) for r in runs["local, 1 worker"][0]) / n
    print(
        f"{n} trials of {spec.name!r} (campaign seed 0), mean {mean_ticks:.0f} ticks "
        f"= {mean_ticks / 60:.1f} s of sim time per trial"
    )
    rate = {}
    for label, (_rows, wall) in runs.items():
        rate[label] = 3600.0 * n / wall
        print(f"{label:22s} {wall:7.1f} s wall  {rate[label]:8.0f} trials/h")
    one, two = rate["local, 1 worker"], rate["local, 2 workers"]
    print(f"ratio [local, 2 workers] / [local, 1 worker]: x{two / one:.2f} (ideal x2)")
    if "ray (local), 2 CPUs" in rate:
        ray_rate = rate["ray (local), 2 CPUs"]
        print(f"ratio [ray (local), 2 CPUs] / [local, 2 workers]: x{ray_rate / two:.2f}")
    reference = runs["local, 1 worker"][0]
    same = all(rows == reference for rows, _ in runs.values())
    print(f"rows identical across engines: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
