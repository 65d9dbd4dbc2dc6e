"""Success rate with its Wilson score interval, and the summary of a campaign's rows."""

from __future__ import annotations

import math

from campaign.outcome import FAILURE_CLASSES

Z95 = 1.959963984540054
"""Two-sided 95 % standard normal quantile."""


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % for the default z); (0, 1) for n = 0.

    centre = (p̂ + z²/2n) / (1 + z²/n), half-width = z·√(p̂(1−p̂)/n + z²/4n²) / (1 + z²/n).
    """
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def summarize(rows: list[dict]) -> dict:
    """Success rate, its 95 % interval, and per failure class the count and the seeds (a
    trial counts in every class it failed; ``first`` counts it only in its first class)."""
    n = len(rows)
    ok = sum(int(r["success"]) for r in rows)
    lo, hi = wilson_interval(ok, n)
    classes = {}
    for name in FAILURE_CLASSES:
        seeds = [int(r["trial_seed"]) for r in rows if name in str(r["failures"]).split(";")]
        first = [int(r["trial_seed"]) for r in rows if r["first_failure"] == name]
        classes[name] = {"count": len(seeds), "first": len(first), "seeds": seeds}
    return {
        "trials": n,
        "successes": ok,
        "success_rate": ok / n if n else math.nan,
        "wilson_95": [lo, hi],
        "failures": classes,
    }
