"""The vectorized ZMP reference equals the per-sample reference implementation."""

from __future__ import annotations

import numpy as np
import pytest

from common.messages import Footstep
from services.central_mpc.zmp_reference import (
    zmp_reference,
    zmp_reference_at,
    zmp_reference_samples,
)


def _random_plan(rng: np.random.Generator, n: int) -> list[Footstep]:
    """Walk-like plan: overlapping steps (double support), some gaps, some equal times."""
    steps, t = [], 0.0
    for k in range(n):
        dur = float(rng.choice([0.4, 0.6, rng.uniform(0.2, 1.0)]))
        t_start = t
        t_end = t_start + dur
        steps.append(
            Footstep(
                x=float(rng.normal(0.0, 1.0)),
                y=float(rng.normal(0.0, 1.0)),
                yaw=float(rng.uniform(-np.pi, np.pi)),
                side="left" if k % 2 else "right",
                t_start=t_start,
                t_end=t_end,
            )
        )
        kind = rng.integers(4)
        if kind == 0:  # gap
            t = t_end + float(rng.uniform(0.01, 0.3))
        elif kind == 1:  # landed together with the next one
            t = t_start
        else:  # double support overlap
            t = t_end - float(rng.uniform(0.0, 0.5 * dur))
    order = rng.permutation(n) if rng.random() < 0.3 else np.arange(n)
    return [steps[i] for i in order]


@pytest.mark.parametrize("seed", range(40))
def test_vectorized_reference_equals_per_sample(seed: int) -> None:
    rng = np.random.default_rng(seed)
    steps = _random_plan(rng, int(rng.integers(1, 12)))
    t_lo = min(s.t_start for s in steps) - 0.5
    t_hi = max(s.t_end for s in steps) + 0.5
    ts = np.concatenate(
        [
            rng.uniform(t_lo, t_hi, 300),
            [s.t_start for s in steps],  # exact boundaries
            [s.t_end for s in steps],
        ]
    )
    expected = np.array([zmp_reference_at(steps, float(t)) for t in ts])
    got = zmp_reference_samples(steps, ts)
    np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-12)
    T, N = 1.0 / 60.0, 72
    t0 = float(rng.uniform(t_lo, t_hi))
    ref = np.array([zmp_reference_at(steps, t0 + (j + 1) * T) for j in range(N)])
    np.testing.assert_allclose(zmp_reference(steps, t0, T, N), ref, rtol=0.0, atol=1e-12)


def test_vectorized_reference_ties_and_duplicates() -> None:
    a = Footstep(x=0.0, y=0.1, yaw=0.0, side="left", t_start=0.0, t_end=1.0)
    b = Footstep(x=0.2, y=-0.1, yaw=0.0, side="right", t_start=0.0, t_end=1.0)
    c = Footstep(x=0.4, y=0.1, yaw=0.0, side="left", t_start=1.0, t_end=2.0)
    a2 = Footstep(x=0.0, y=0.1, yaw=0.0, side="left", t_start=0.0, t_end=1.0)  # equal, not a
    ts = np.linspace(-0.5, 2.5, 61)
    for steps in ([a, b, c], [b, a, c], [a, b], [a, a2, c], [a, b, c, a2], [a], [c, a]):
        expected = np.array([zmp_reference_at(steps, float(t)) for t in ts])
        np.testing.assert_allclose(zmp_reference_samples(steps, ts), expected, rtol=0, atol=1e-12)
    with pytest.raises(ValueError):
        zmp_reference_samples([], ts)
