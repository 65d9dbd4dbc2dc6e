"""The planner service over a real router: each refusal is answered, and it keeps serving."""

from __future__ import annotations

import json
import math
import threading
import time

import pytest

from common import messages as m
from services.planner.service import heading as service_heading
from tests.conftest import BusEnv, wait_for


@pytest.fixture(scope="module")
def planner(bus_env: BusEnv) -> BusEnv:
    bus_env.spawn("planner-svc", "-m", "services.planner")
    with bus_env.bus() as bus:
        wait_for(lambda: bus.alive(bus.keys.alive("planner")), timeout=60, what="planner up")
    return bus_env


def collect(bus, key: str, kind: type[m.Message]) -> list:
    got: list = []
    lock = threading.Lock()

    def store(_k: str, msg: m.Message) -> None:
        with lock:
            got.append(msg)

    bus.subscribe(key, kind, store, lambda *a: None)
    return got


@pytest.mark.parametrize(
    ("goal", "says"),
    [
        ({"x": 9.0, "y": 1.0, "yaw": 0.0}, "outside the map"),
        ({"x": 1.6, "y": 1.35, "yaw": 0.0}, "obstacle"),  # the box in the middle of the room
        ({"x": 1.0, "y": "one"}, "Expected `float`"),
    ],
    ids=["outside-map", "in-collision", "malformed"],
)
def test_a_refused_goal_is_answered_on_the_error_key_with_the_reason(
    planner: BusEnv, goal: dict, says: str
) -> None:
    with planner.bus() as bus:
        errors = collect(bus, bus.keys.error("planner"), m.Error)
        time.sleep(0.3)
        bus.session.put(bus.keys.goal, json.dumps(goal).encode())
        wait_for(lambda: errors, timeout=30, what="the refusal")
    assert errors[0].key == bus.keys.goal
    assert says in errors[0].reason


def test_a_start_in_collision_is_refused_in_the_query_reply(planner: BusEnv) -> None:
    with planner.bus() as bus:
        request = {"x": 2.1, "y": 2.1, "yaw": 0.0, "start": [1.6, 1.35, 0.0]}
        replies = bus.get(bus.keys.planner_plan, payload=json.dumps(request).encode(), timeout=30)
    assert len(replies) == 1 and replies[0][2] is False
    assert b"start" in replies[0][1]


def test_the_plan_queryable_answers_a_path_from_selector_parameters(planner: BusEnv) -> None:
    with planner.bus() as bus:
        replies = bus.get(f"{bus.keys.planner_plan}?x=1.3;y=0.7;yaw=0.0", timeout=60)
        status = m.decode(bus.get(bus.keys.status("planner"))[0][1], m.Status)
    assert replies and replies[0][2], replies
    path = m.decode(replies[0][1], m.Path)
    assert path.poses[-1][0] == pytest.approx(1.3, abs=1e-6)
    assert path.cost_s > 0 and path.expansions > 0
    assert status.state == "running"


def test_a_goal_publishes_the_path_and_both_robots_footsteps(planner: BusEnv) -> None:
    with planner.bus() as bus:
        paths = collect(bus, bus.keys.planner_path, m.Path)
        steps = collect(bus, bus.keys.planner_footsteps, m.PlannerFootsteps)
        time.sleep(0.3)
        bus.put(bus.keys.goal, m.Goal(x=1.3, y=0.9, yaw=0.0))
        wait_for(lambda: paths and steps, timeout=60, what="path and footsteps")
    assert paths[0].goal.y == 0.9
    assert [r.robot for r in steps[0].robots] == [1, 2]
    assert all(r.steps for r in steps[0].robots)


@pytest.mark.parametrize(
    ("yaw", "heading"),
    [
        (0.5, 0.5),
        (math.pi, math.pi),
        (-math.pi, -math.pi),
        (7.0, 7.0 - 2 * math.pi),
        (-99.0, -99.0 + 32 * math.pi),
    ],
)
def test_a_goal_heading_is_wrapped_into_minus_pi_to_pi(yaw: float, heading: float) -> None:
    assert service_heading(yaw) == pytest.approx(heading)
