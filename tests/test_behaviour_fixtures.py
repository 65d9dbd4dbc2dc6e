"""Behaviour pinned by fixtures: a refactor that changes any number here changed behaviour.

A change that alters behaviour on purpose re-records them and says why in its commit:
``python -m tests.test_behaviour_fixtures`` writes both files anew. Numbers are compared to
:data:`ATOL` / :data:`RTOL`, not bit for bit: the BLAS kernels NumPy picks differ between
CPUs in the last bits (a different summation order), which a bitwise digest would report as
a change of behaviour on every other machine; a change of behaviour moves them by far more.

- ``fixtures/default_truth.npz``: per tick of the default scenario's ``sim/truth`` (from the
  in-process composition, goal sent at tick 0, run to the plan's end + 3 s) the table pose
  and, per robot, the CoM, torso yaw, measured ZMP, hands and feet (:func:`truth_row`).
- ``fixtures/reproduce.json``: ``tandem reproduce FIG --json`` for every figure.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from common import messages as m
from common.config import load_scenario

pytestmark = pytest.mark.composition  # in-process only: CI runs it beside the deployments

FIXTURES = Path(__file__).parent / "fixtures"
TRUTH = FIXTURES / "default_truth.npz"
ATOL = 1e-6
"""Absolute tolerance: m, rad, and the figures' own units."""
RTOL = 1e-6


def truth_row(truth: m.Truth) -> list[float]:
    """The numbers of one tick's truth that the fixture pins, m and rad, world."""
    row = list(truth.table)
    for r in truth.robots:
        row += [*r.com, r.yaw, *r.zmp]
        for v in (*r.hands, *r.feet):
            row += list(v)
    return row


def _run_default(ticks: int | None) -> np.ndarray:
    from common.loop import Composition

    s = load_scenario()
    c = Composition(s)
    g = s.world.goal
    assert g is not None
    end = c.send_goal((g.x, g.y, g.yaw))
    n = math.ceil((end + 3.0) / s.model.T) if ticks is None else ticks
    return np.array([truth_row(c.tick().truth) for _ in range(n)])


def _assert_truth_matches(got: np.ndarray, want: np.ndarray) -> None:
    assert got.shape == want.shape, (got.shape, want.shape)
    off = ~np.isclose(got, want, rtol=RTOL, atol=ATOL)
    ticks = np.flatnonzero(off.any(axis=1))
    assert ticks.size == 0, (
        f"truth differs from tick {ticks[0]} (by up to {np.abs(got - want).max():.3g})"
    )


def assert_recorded_truth_matches_the_fixture(
    truths: list[m.Truth], upto: int | None = None, min_ticks: int = 7000
) -> None:
    """A deployment's recorded ``sim/truth`` of the default scenario (its goal sent at tick 0)
    is the fixture's, tick for tick, to :data:`ATOL` / :data:`RTOL`: on the ticks both hold
    (a run ends 1 s after its goal, the fixture 3 s after the plan), before ``upto`` if given,
    and at least ``min_ticks`` of them."""
    got = np.array([truth_row(t) for t in truths])
    want = np.load(TRUTH)["truth"]
    n = min(len(got), len(want), len(got) if upto is None else upto)
    assert n >= min_ticks, (len(got), len(want), upto)
    _assert_truth_matches(got[:n], want[:n])


def test_the_default_scenarios_first_20_seconds_of_truth_match_the_fixture() -> None:
    want = np.load(TRUTH)["truth"][:1200]
    _assert_truth_matches(_run_default(len(want)), want)


@pytest.mark.slow
def test_the_default_scenarios_whole_truth_matches_the_fixture() -> None:
    want = np.load(TRUTH)["truth"]
    _assert_truth_matches(_run_default(None), want)


@pytest.mark.parametrize("fig", ["fig5", "fig9", "fig10", "fig11", "fig13", "fig14"])
def test_the_paper_reproductions_json_matches_the_fixture(fig: str) -> None:
    from reproduction.figures import run

    want = json.loads((FIXTURES / "reproduce.json").read_text())[fig]
    got, _ = run(fig)
    assert _close(json.loads(json.dumps({"figure": fig, "model": "derived", **got})), want)


def _close(got: object, want: object) -> bool:
    """Equal JSON trees, numbers to :data:`RTOL` / :data:`ATOL`."""
    if isinstance(want, dict):
        return (
            isinstance(got, dict)
            and got.keys() == want.keys()
            and all(_close(got[k], want[k]) for k in want)
        )
    if isinstance(want, list):
        return (
            isinstance(got, list)
            and len(got) == len(want)
            and all(_close(g, w) for g, w in zip(got, want, strict=True))
        )
    if isinstance(want, float) and isinstance(got, int | float):
        return math.isclose(got, want, rel_tol=RTOL, abs_tol=ATOL)
    return got == want


def _record() -> None:
    """Write both fixtures from the current code."""
    from reproduction.figures import run

    np.savez_compressed(TRUTH, truth=_run_default(None))
    figures = {}
    for fig in ("fig5", "fig9", "fig10", "fig11", "fig13", "fig14"):
        got, _ = run(fig)
        figures[fig] = json.loads(json.dumps({"figure": fig, "model": "derived", **got}))
    (FIXTURES / "reproduce.json").write_text(json.dumps(figures, indent=1, sort_keys=True))


if __name__ == "__main__":
    _record()
