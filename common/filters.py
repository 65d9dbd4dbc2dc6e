"""First-order low-pass filter, the one every estimator uses.

Discretised as y ← y + α (u − y) with α = dt / (τ + dt): the backward-Euler step of
τ ẏ = u − y, stable for any dt > 0 and τ ≥ 0 (τ = 0 passes the input through).
"""

from __future__ import annotations

from typing import TypeVar

from common.arrays import Array

Value = TypeVar("Value", float, Array)


def low_pass_gain(dt: float, time_constant: float) -> float:
    """α = dt / (τ + dt) for a sample period ``dt`` (s) and time constant ``τ`` (s)."""
    return dt / (time_constant + dt)


def low_pass(previous: Value, sample: Value, gain: float) -> Value:
    """One filter step: y + α (u − y)."""
    return previous + gain * (sample - previous)
