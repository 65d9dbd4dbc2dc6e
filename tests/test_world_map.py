"""Occupancy grid and oriented-rectangle queries of common.world_map."""

from __future__ import annotations

import math

import numpy as np
import pytest

from common.config import Box, Cylinder, WorldConfig, load_scenario
from common.world_map import Rect, WorldMap, system_footprint
from services.planner.exact import rect_clearance

RES = 0.025
MARGIN = 0.05
HALF_DIAG = RES * math.sqrt(0.5)


def _world(*obstacles: Box | Cylinder) -> WorldConfig:
    return WorldConfig(size_x=3.0, size_y=2.0, obstacles=list(obstacles))


def test_yawed_box_occupies_its_rotated_area_not_its_axis_aligned_bounds():
    # A 1.0 x 0.1 m bar at 45°: its axis-aligned bounding box corner region stays free.
    wm = WorldMap(_world(Box(x=1.5, y=1.0, yaw=math.pi / 4, size_x=1.0, size_y=0.1)), RES, MARGIN)
    assert wm.point_occupied(1.5 + 0.3, 1.0 + 0.3)  # on the bar's axis
    assert not wm.point_occupied(1.5 + 0.3, 1.0 - 0.3)  # inside the bounds, off the bar


def test_cylinder_is_inflated_by_the_margin_and_no_more_than_a_cell():
    wm = WorldMap(_world(Cylinder(x=1.0, y=1.0, radius=0.2)), RES, MARGIN)
    # Any point within radius + margin is occupied (conservative rounding).
    for r in np.linspace(0.0, 0.2 + MARGIN, 12):
        assert wm.point_occupied(1.0 + r, 1.0)
    # Beyond radius + margin + a cell diagonal the grid is free.
    assert not wm.point_occupied(1.0 + 0.2 + MARGIN + 2 * HALF_DIAG + 1e-3, 1.0)


def test_map_border_counts_as_an_obstacle():
    wm = WorldMap(_world(), RES, MARGIN)
    assert wm.point_occupied(0.0, 1.0)
    assert wm.point_occupied(1.5, 2.0 - MARGIN + 0.01)
    assert not wm.point_occupied(1.5, 1.0)
    assert wm.point_occupied(-1.0, 1.0)  # outside the grid


def test_rect_queries_agree_with_exact_clearance():
    """No rectangle within the margin is missed; false alarms only within ~2 half cells."""
    world = _world(
        Box(x=1.0, y=1.0, yaw=0.4, size_x=0.5, size_y=0.3), Cylinder(x=2.2, y=0.8, radius=0.25)
    )
    wm = WorldMap(world, RES, MARGIN)
    rng = np.random.default_rng(7)
    checked_free = checked_hit = 0
    for _ in range(400):
        rect = Rect(
            float(rng.uniform(0.2, 2.8)),
            float(rng.uniform(0.2, 1.8)),
            float(rng.uniform(0.05, 0.4)),
            float(rng.uniform(0.05, 0.3)),
            float(rng.uniform(-math.pi, math.pi)),
        )
        clearance = rect_clearance(rect, world)
        hit = wm.rect_collides(rect)
        if clearance <= MARGIN:
            assert hit, (rect, clearance)
            checked_hit += 1
        elif clearance > MARGIN + 4 * HALF_DIAG:
            assert not hit, (rect, clearance)
            checked_free += 1
    assert checked_free > 50 and checked_hit > 50


def test_vectorised_foot_query_matches_single_queries():
    world = _world(Box(x=1.0, y=1.0, yaw=0.3, size_x=0.4, size_y=0.4))
    wm = WorldMap(world, RES, MARGIN)
    rng = np.random.default_rng(3)
    poses = np.column_stack(
        [rng.uniform(0.3, 2.7, 200), rng.uniform(0.3, 1.7, 200), rng.uniform(-3, 3, 200)]
    )
    many = wm.rects_collide(poses, 0.16, 0.088)
    single = [wm.foot_collides(x, y, t, 0.16, 0.088) for x, y, t in poses]
    assert many.tolist() == single
    assert 0 < many.sum() < len(many)


def test_system_footprint_spans_both_robot_bodies_and_the_table():
    sc = load_scenario()
    rects = system_footprint(sc)
    half_span = max(abs(r.cx) + 0.5 * r.length for r in rects)
    assert half_span == pytest.approx(0.5 * sc.model.L + 0.5 * sc.planner.robot_depth)
    assert max(r.width for r in rects) == pytest.approx(sc.planner.robot_width)
