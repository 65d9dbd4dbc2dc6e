"""Motion primitive table: data on disk, lattice-aligned ends, dense sweeps, costs."""

from __future__ import annotations

import math
from collections import Counter

import pytest

from common.config import load_scenario
from services.planner.primitives import (
    DEFAULT_PATH,
    generate_primitives,
    heading_angle,
    load_primitives,
    primitive_duration,
    to_json,
)


@pytest.fixture(scope="module")
def table():
    return load_primitives(DEFAULT_PATH)


def test_json_table_is_what_the_generator_produces(table):
    assert to_json(table) == to_json(generate_primitives(table.resolution, table.headings))
    sc = load_scenario()
    assert (table.resolution, table.headings) == (sc.planner.resolution, sc.planner.headings)


def test_every_heading_has_the_pairs_motion_set(table):
    for h in range(table.headings):
        kinds = Counter(p.kind for p in table.from_heading(h))
        assert kinds == {
            "forward": 2,
            "backward": 2,
            "sidestep": 2,
            "turn": 2,
            "arc_forward": 2,
            "arc_backward": 2,
        }


def test_primitives_start_and_end_on_lattice_states(table):
    res, dth = table.resolution, 2 * math.pi / table.headings
    for p in table.primitives:
        x0, y0, t0 = p.samples[0]
        x1, y1, t1 = p.samples[-1]
        assert (x0, y0) == (0.0, 0.0) and t0 == pytest.approx(
            heading_angle(p.start_heading, table.headings)
        )
        assert (x1, y1) == pytest.approx((p.dx * res, p.dy * res), abs=1e-9)
        assert t1 - t0 == pytest.approx(p.dh * dth, abs=1e-9)


def test_swept_samples_move_the_footprint_by_at_most_half_a_cell(table):
    res, r = table.resolution, table.max_radius
    for p in table.primitives:
        for a, b in zip(p.samples, p.samples[1:], strict=False):
            motion = math.dist(a[:2], b[:2]) + r * abs(b[2] - a[2])
            assert motion <= 0.5 * res + 1e-9


def test_directions_follow_the_heading_within_the_snapping_error(table):
    for p in table.primitives:
        if p.kind in ("turn",):
            assert (p.dx, p.dy) == (0, 0)
            continue
        th = heading_angle(p.start_heading, table.headings) + 0.5 * p.dh * 2 * math.pi / 16
        want = {
            "forward": th,
            "arc_forward": th,
            "backward": th + math.pi,
            "arc_backward": th + math.pi,
        }.get(p.kind)
        got = math.atan2(p.dy, p.dx)
        if want is None:  # sidestep: perpendicular to the heading
            assert abs(abs(math.remainder(got - th, 2 * math.pi)) - math.pi / 2) < 0.2
        else:
            assert abs(math.remainder(got - want, 2 * math.pi)) < 0.2


def test_costs_are_durations_at_the_pairs_speeds(table):
    sc = load_scenario()
    v, vs, w = sc.gait.walking_speed, sc.planner.sidestep_speed, sc.planner.turn_rate
    res = table.resolution
    for p in table.from_heading(0):
        c = primitive_duration(p, v, vs, w, res)
        if p.kind == "forward":
            assert c == pytest.approx(abs(p.dx) * res / v)
        elif p.kind == "sidestep":
            assert c == pytest.approx(abs(p.dy) * res / vs)
        elif p.kind == "turn":
            assert c == pytest.approx(2 * math.pi / 16 / w)
        # Never faster than the fastest speed allows (keeps the A* heuristic admissible).
        assert c >= math.hypot(p.dx, p.dy) * res / max(v, vs) - 1e-12
