"""Each of the synchronization FSM's states 2-5 (Fig. 7) forced mid-walk by a slip, on a
straight route, a route with a 90° turn and a route ending in a half turn: the pair comes
back in sync and carries on (issue 17), in the composition with MuJoCo physics.

A slip of robot 2 along the carrying axis changes the torsos' separation by its size; the
FSM's thresholds (ε1 = −1, ε2 = −2.5, ε3 = 1, ε4 = 2.5 cm) pick the state: 1.8 cm toward the
partner → state 2, 3 cm → state 3; 1.8 cm away → state 4, 3 cm → state 5. With lowered
thresholds (:data:`LOWERED`, the straight route) slips of 0.8 and 1.6 cm do the same.

Acceptance per case: RP_err back inside (ε1, ε3) within ``RECOVERY_STEPS`` steps of the
slip and the FSM in state 1 from then on, the measured ZMP inside the support polygon on
every tick, each CoM no farther from its feet than before the slip + 1 cm, no collision,
the torso yaw within ``YAW_TOLERANCE`` of its feet's, and the goal within 5 cm and 0.05 rad.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from common.config import scenario_from_dict
from common.geometry import wrap_angle
from common.loop import Composition
from common.messages import SlipCmd

pytestmark = [pytest.mark.slow, pytest.mark.composition]

RECOVERY_STEPS = 12
"""Steps (one foot each, ``gait.step_duration`` apart) the pair may take to get back in sync."""
YAW_TOLERANCE = 0.15
"""Torso yaw against the mean yaw of its feet in contact, rad (one step's yaw change)."""

ROUTES = {
    "straight": ((1.0, 3.0, 0.0), (3.5, 3.0, 0.0)),
    "turn": ((1.0, 1.2, 0.0), (3.6, 3.6, math.pi / 2)),
    "half_turn": ((1.2, 3.0, 0.0), (3.8, 3.0, math.pi)),
}
SLIPS = {2: -0.018, 3: -0.03, 4: 0.018, 5: 0.03}
"""Along-axis slip of robot 2 (m; − toward robot 1) that forces each state."""
LOWERED = {"eps1": -0.005, "eps2": -0.012, "eps3": 0.005, "eps4": 0.012, "hysteresis": 0.001}
"""Thresholds at half the paper's and less (m): the FSM reacts to slips of under a cm."""
LOWERED_SLIPS = {2: -0.008, 3: -0.016, 4: 0.008, 5: 0.016}
"""Along-axis slip of robot 2 (m) that forces each state with :data:`LOWERED` thresholds."""


def _scenario(route: str) -> dict:
    (sx, sy, syaw), (gx, gy, gyaw) = ROUTES[route]
    return {
        "name": f"fsm_{route}",
        "world": {
            "size_x": 5.0,
            "size_y": 5.0,
            "start": {"x": sx, "y": sy, "yaw": syaw},
            "goal": {"x": gx, "y": gy, "yaw": gyaw},
            "table": {"length": 0.6, "width": 0.2, "mass": 0.3},
        },
        "model": {"L": 0.8, "m0": 0.3},  # the table's length + both hands' offsets
    }


@pytest.mark.parametrize("state", sorted(SLIPS))
@pytest.mark.parametrize("route", sorted(ROUTES))
def test_a_slip_that_forces_a_state_is_recovered(route: str, state: int) -> None:
    _assert_recovered(_scenario(route), state, SLIPS[state])


@pytest.mark.parametrize("state", sorted(LOWERED_SLIPS))
def test_with_lowered_thresholds_a_smaller_slip_forces_a_state_and_is_recovered(
    state: int,
) -> None:
    raw = _scenario("straight")
    raw["fsm"] = LOWERED
    _assert_recovered(raw, state, LOWERED_SLIPS[state])


def _assert_recovered(raw: dict, state: int, slip: float) -> None:
    """Run ``raw`` with robot 2 slipping ``slip`` (m) along the carrying axis at 40 % of the
    plan; assert that the slip forces ``state`` and the acceptance of the module docstring."""
    s = scenario_from_dict(raw)
    c = Composition(s)
    g = s.world.goal
    assert g is not None
    end = c.send_goal((g.x, g.y, g.yaw))
    T = s.model.T
    slip_tick = round(0.4 * end / T)
    ticks = math.ceil((end + 4.0) / T)
    com_feet: list[float] = []
    states: list[tuple[int, ...]] = []
    yaw_error = 0.0
    for k in range(ticks):
        if k == slip_tick:
            theta = c.world.truth().table[2]  # along the carrying axis, robot 1 → robot 2
            c.world.apply(SlipCmd(robot=2, dx=slip * math.cos(theta), dy=slip * math.sin(theta)))
        rec = c.tick()
        truth = rec.truth
        assert not truth.collision, f"collision on tick {k}"
        assert all(r.zmp_in_support for r in truth.robots), f"ZMP out of support on tick {k}"
        feet = [np.array(r.feet) for r in truth.robots]
        com_feet.append(
            max(
                math.dist(r.com[:2], f[:, :2].mean(axis=0))
                for r, f in zip(truth.robots, feet, strict=True)
            )
        )
        for r, f in zip(truth.robots, feet, strict=True):
            mean_yaw = math.atan2(np.sin(f[:, 2]).mean(), np.cos(f[:, 2]).mean())
            yaw_error = max(yaw_error, abs(wrap_angle(r.yaw - mean_yaw)))
        states.append(tuple(st.fsm_state for st in rec.states.values()))
    after = states[slip_tick:]
    assert any(state in f for f in after), f"the slip did not force state {state}"
    back = slip_tick + round(RECOVERY_STEPS * s.gait.step_duration / T)
    assert all(f == (1, 1) for f in states[back:]), "not back in state 1 in time"
    assert max(com_feet[slip_tick:]) <= max(com_feet[:slip_tick]) + 0.01
    assert yaw_error <= YAW_TOLERANCE, yaw_error
    table = c.world.truth().table
    assert math.dist(table[:2], (g.x, g.y)) < 0.05, table
    assert abs(wrap_angle(table[2] - g.yaw)) < 0.05, table
