"""The planner's answer to a goal (``services/planner/progress.py``): a status at once, one a
second of sim time on the way, and ``reached`` once, after the pair has stood at the goal."""

from __future__ import annotations

import math

import pytest

from services.planner.progress import PROGRESS_EVERY_S, REACHED_HOLD_S, GoalProgress

GOAL = (2.0, 1.0, math.pi / 2)
DT = 1 / 60
"""One tick, sim s."""


def test_a_new_goal_is_answered_at_once_with_its_distance() -> None:
    first = GoalProgress(0.05, 0.05).start(GOAL, (1.0, 1.0, math.pi / 2), stamp=3.0)
    assert first.distance_m == pytest.approx(1.0) and first.heading_error_rad == pytest.approx(0)
    assert not first.reached


def test_the_walk_is_reported_once_a_second_of_sim_time() -> None:
    progress = GoalProgress(0.05, 0.05)
    progress.start(GOAL, (1.0, 1.0, 0.0), stamp=0.0)
    sent = [
        k * DT
        for k in range(1, 301)
        if progress.update(k * DT, (1.0 + k * 0.001, 1.0, 0.0), standing=False) is not None
    ]
    assert sent == pytest.approx([PROGRESS_EVERY_S * n for n in range(1, 6)], abs=DT)


def test_the_goal_is_reached_once_after_the_pair_has_stood_within_tolerance() -> None:
    progress = GoalProgress(0.05, 0.05)
    progress.start(GOAL, (1.0, 1.0, 0.0), stamp=0.0)
    at_goal = (2.02, 1.01, math.pi / 2 + 0.01)
    # within tolerance but still stepping: not reached, however long
    assert not any(
        s.reached for k in range(1, 200) if (s := progress.update(k * DT, at_goal, False))
    )
    reached = [
        (k * DT, s)
        for k in range(200, 400)
        if (s := progress.update(k * DT, at_goal, True)) is not None and s.reached
    ]
    ((stamp, status),) = reached
    assert stamp == pytest.approx(200 * DT + REACHED_HOLD_S, abs=DT)
    assert status.distance_m == pytest.approx(math.hypot(0.02, 0.01))
    assert status.goal == GOAL
    assert progress.update(10.0, at_goal, True) is None  # nothing more until the next goal


def test_standing_off_the_goal_is_not_reaching_it() -> None:
    progress = GoalProgress(0.05, 0.05)
    progress.start(GOAL, (1.0, 1.0, 0.0), stamp=0.0)
    turned = (2.0, 1.0, 0.0)  # there, but the carrying axis is a quarter turn off
    statuses = [progress.update(k * DT, turned, True) for k in range(1, 600)]
    assert not any(s.reached for s in statuses if s is not None)
    assert progress.goal == GOAL
