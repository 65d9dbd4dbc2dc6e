"""First-order low-pass filter, the one every estimator uses.

Discretised as y ← y + α (u − y) with α = dt / (τ + dt): the backward-Euler step of
τ ẏ = u − y, stable for any dt > 0 and τ ≥ 0 (τ = 0 passes the input through).
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np

from common.arrays import Array

Value = TypeVar("Value", float, Array)


def low_pass_gain(dt: float, time_constant: float) -> float:
    """α = dt / (τ + dt) for a sample period ``dt`` (s) and time constant ``τ`` (s)."""
    return dt / (time_constant + dt)


def low_pass(previous: Value, sample: Value, gain: float) -> Value:
    """One filter step: y + α (u − y)."""
    return previous + gain * (sample - previous)


class LowPass:
    """A first-order low-pass filter of a scalar or an array signal.

    Args:
        dt: sample period, s.
        time_constant: τ, s.

    The first sample initialises the output (no start-up transient from zero).
    """

    def __init__(self, dt: float, time_constant: float) -> None:
        self.gain = low_pass_gain(dt, time_constant)
        self.value: float | Array | None = None

    def reset(self) -> None:
        """Forget the output: the next sample initialises it again."""
        self.value = None

    def update(self, sample: float | Array) -> float | Array:
        """Filter one sample; returns the new output."""
        if self.value is None:
            self.value = np.array(sample, dtype=float) if isinstance(sample, np.ndarray) else sample
        else:
            self.value = low_pass(self.value, sample, self.gain)  # type: ignore[type-var]
        return self.value
