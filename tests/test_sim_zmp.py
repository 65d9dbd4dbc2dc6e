"""services/simulator/zmp.py: the signed distance to the support polygon's edge."""

from __future__ import annotations

import math

import pytest

from services.simulator.zmp import convex_hull, inside_polygon, polygon_margin

SQUARE = convex_hull([(0.0, 0.0), (0.1, 0.0), (0.1, 0.2), (0.0, 0.2)])


def test_polygon_margin_is_the_distance_to_the_nearest_edge_inside() -> None:
    assert polygon_margin((0.05, 0.1), SQUARE) == pytest.approx(0.05)
    assert polygon_margin((0.02, 0.19), SQUARE) == pytest.approx(0.01)
    assert polygon_margin((0.0, 0.1), SQUARE) == pytest.approx(0.0)


def test_polygon_margin_is_minus_the_distance_to_the_polygon_outside() -> None:
    assert polygon_margin((0.15, 0.1), SQUARE) == pytest.approx(-0.05)
    assert polygon_margin((0.13, 0.24), SQUARE) == pytest.approx(-0.05)  # off a corner: 3-4-5
    assert not inside_polygon((0.13, 0.24), SQUARE)


def test_polygon_margin_of_a_degenerate_hull_is_never_inside() -> None:
    assert polygon_margin((0.0, 0.0), []) == -math.inf
    assert polygon_margin((0.0, 0.1), [(0.0, 0.0), (0.0, 0.2)]) == pytest.approx(0.0)
    assert polygon_margin((0.3, 0.0), [(0.0, 0.0)]) == pytest.approx(-0.3)
