"""The shared low-pass: exactly y + α (u − y) with α = dt / (τ + dt), bit for bit, on floats
and arrays (the estimators' outputs must not change by a rounding when they adopt it)."""

import numpy as np

from common.filters import low_pass, low_pass_gain


def test_the_step_is_the_textbook_expression_bit_for_bit():
    rng = np.random.default_rng(15)
    dt = 1.0 / 60.0
    for tau in (0.0, 0.05, 0.1, 3.0):
        a = low_pass_gain(dt, tau)
        assert a == dt / (tau + dt)
        y, u = rng.normal(size=(2, 100))
        for yi, ui in zip(y, u, strict=True):
            assert low_pass(float(yi), float(ui), a) == float(yi) + a * (float(ui) - float(yi))
        assert np.array_equal(low_pass(y, u, a), y + a * (u - y))
