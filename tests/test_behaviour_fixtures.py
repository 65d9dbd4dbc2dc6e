"""Behaviour pinned by fixtures: a refactor that changes any number here changed behaviour.

A change that alters behaviour on purpose re-records them and says why in its commit:
``python -m tests.test_behaviour_fixtures`` writes both files anew. The truth fixture was
recorded before the redesign of issue 15 and re-recorded once after it, when the MPC began
to solve on the separation measured through the table and to send its rest separation Δx_c*
with each command (issue 17).

- ``fixtures/default_truth.b2``: one BLAKE2b-64 digest per tick of the default scenario's
  ``sim/truth`` (msgspec JSON of :class:`~common.messages.Truth`, header sender "simulator",
  seq 0), from the in-process composition, goal sent at tick 0, run to the plan's end + 3 s.
- ``fixtures/reproduce.json``: ``tandem reproduce FIG --json`` for every figure.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import msgspec
import pytest

from common.config import load_scenario

FIXTURES = Path(__file__).parent / "fixtures"


def _truth_digests() -> list[str]:
    return (FIXTURES / "default_truth.b2").read_text().split()


def _run_default(ticks: int | None) -> list[str]:
    from common.loop import Composition

    s = load_scenario()
    c = Composition(s)
    g = s.world.goal
    assert g is not None
    end = c.send_goal((g.x, g.y, g.yaw))
    n = math.ceil((end + 3.0) / s.model.T) if ticks is None else ticks
    enc = msgspec.json.Encoder()
    return [
        hashlib.blake2b(enc.encode(c.tick().truth), digest_size=8).hexdigest() for _ in range(n)
    ]


def _first_difference(got: list[str], want: list[str]) -> int | None:
    for k, (a, b) in enumerate(zip(got, want, strict=False)):
        if a != b:
            return k
    return None if len(got) == len(want) else min(len(got), len(want))


def test_the_default_scenarios_first_20_seconds_of_truth_match_the_fixture() -> None:
    want = _truth_digests()[:1200]
    got = _run_default(len(want))
    assert _first_difference(got, want) is None, (
        f"truth differs from tick {_first_difference(got, want)}"
    )


@pytest.mark.slow
def test_the_default_scenarios_whole_truth_matches_the_fixture() -> None:
    want = _truth_digests()
    got = _run_default(None)
    assert _first_difference(got, want) is None, (
        f"truth differs from tick {_first_difference(got, want)}"
    )


@pytest.mark.parametrize("fig", ["fig5", "fig9", "fig10", "fig11", "fig13", "fig14"])
def test_the_paper_reproductions_json_matches_the_fixture(fig: str) -> None:
    from reproduction.figures import run

    want = json.loads((FIXTURES / "reproduce.json").read_text())[fig]
    got, _ = run(fig)
    assert json.loads(json.dumps({"figure": fig, "model": "derived", **got})) == want


def _record() -> None:
    """Write both fixtures from the current code."""
    from reproduction.figures import run

    (FIXTURES / "default_truth.b2").write_text("\n".join(_run_default(None)) + "\n")
    figures = {}
    for fig in ("fig5", "fig9", "fig10", "fig11", "fig13", "fig14"):
        got, _ = run(fig)
        figures[fig] = json.loads(json.dumps({"figure": fig, "model": "derived", **got}))
    (FIXTURES / "reproduce.json").write_text(json.dumps(figures, indent=1, sort_keys=True))


if __name__ == "__main__":
    _record()
