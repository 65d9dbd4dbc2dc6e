"""The per-robot state: where a robot starts, where its feet are, in which frame."""

import math

import numpy as np

from common.config import load_scenario
from common.messages import Footstep
from services.simulator.state import feet_at, feet_in_own_frame, start_state


def _step(side: str, x: float, t_start: float, t_end: float) -> Footstep:
    return Footstep(x=x, y=0.3, yaw=0.1, side=side, t_start=t_start, t_end=t_end)


def _between_feet(st) -> tuple[float, float]:
    return (
        0.5 * (st.rest["left"].x + st.rest["right"].x),
        0.5 * (st.rest["left"].y + st.rest["right"].y),
    )


def test_the_pair_starts_with_its_feet_l_apart_and_its_coms_lean_further_apart():
    sc = load_scenario()
    lean = 0.01
    one, two = start_state(sc, 1, lean), start_state(sc, 2, lean)
    (x1, y1), (x2, y2) = _between_feet(one), _between_feet(two)
    assert math.isclose(math.hypot(x1 - x2, y1 - y2), sc.model.L, abs_tol=1e-12)
    assert math.isclose(math.hypot(*(one.com_ref - two.com_ref)), sc.model.L + lean, abs_tol=1e-12)
    for st in (one, two):
        left, right = st.rest["left"], st.rest["right"]
        separation = math.hypot(left.x - right.x, left.y - right.y)
        assert math.isclose(separation, sc.gait.foot_separation, abs_tol=1e-12)
        assert st.feet == st.rest and all(f.contact for f in st.feet.values())
        assert not st.commanded and st.steps == {"left": [], "right": []}


def test_a_foot_in_its_support_interval_is_in_contact_where_its_step_is():
    st = start_state(load_scenario(), 1, 0.0)
    st.steps = {"left": [_step("left", 0.5, 1.0, 2.0)], "right": []}
    left = feet_at(st, 1.5)["left"]
    assert (left.x, left.y, left.yaw, left.contact) == (0.5, 0.3, 0.1, True)


def test_a_foot_between_two_supports_is_in_the_air():
    st = start_state(load_scenario(), 1, 0.0)
    st.steps = {"left": [_step("left", 0.5, 1.0, 2.0), _step("left", 0.6, 2.4, 3.0)], "right": []}
    assert not feet_at(st, 2.2)["left"].contact
    assert feet_at(st, 2.2)["right"] == st.rest["right"]  # no steps: it stays at rest


def test_a_slip_shifts_the_feet_in_the_world_but_not_in_the_robots_own_frame():
    st = start_state(load_scenario(), 2, 0.0)
    st.slip_offset = np.array([0.02, -0.01])
    st.feet = feet_at(st, 0.0)
    assert st.feet["left"].x == st.rest["left"].x + 0.02
    assert st.feet["left"].y == st.rest["left"].y - 0.01
    own = feet_in_own_frame(st)
    for side in ("left", "right"):
        assert math.isclose(own[side].x, st.rest[side].x, abs_tol=1e-15)
        assert math.isclose(own[side].y, st.rest[side].y, abs_tol=1e-15)
        assert own[side].contact and own[side].z == 0.0
