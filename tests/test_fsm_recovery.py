"""The pair recovers from a slip under a carried mass the model does not know (issue 17's
first failure class), in the composition with MuJoCo physics.

The odometry does not see a slip, so the MPC's state keeps the pair as far apart as before;
the table does see it (eqs. 21-22). With a load heavier than the model's, the planned rest
Δx_c* sits near (or on) eq. 20's bound, and an MPC solving on the odometric separation
kept the pair apart by a phantom amount: the synchronization FSM stayed in state 2 and the
feet walked away from the CoMs. The MPC solves on the separation measured through the table
(services/central_mpc/separation.py), so the FSM's longer and shorter steps close RP_err.

Acceptance per case: goal within 5 cm and 0.05 rad, the measured ZMP inside the support
polygon on every tick, no collision, each CoM no farther from its feet than in the same
run's walking before the slip + 1 cm, the FSM back in state 1 at the end.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from common.config import load_scenario, scenario_from_dict
from common.geometry import wrap_angle
from common.loop import Composition
from common.messages import SlipCmd

pytestmark = [pytest.mark.slow, pytest.mark.composition]


def _room(**overrides: object) -> dict:
    """An open 6 × 6 m room, a straight 4.2 m walk at heading 0 (issue 17's minimal case)."""
    raw = {
        "name": "fsm_recovery",
        "world": {
            "size_x": 6.0,
            "size_y": 6.0,
            "start": {"x": 1.0, "y": 3.0, "yaw": 0.0},
            "goal": {"x": 5.2, "y": 3.0, "yaw": 0.0},
            "table": {"length": 0.6, "width": 0.2, "mass": 0.3},
        },
        "model": {"L": 0.8, "m0": 0.3},
    }
    for dotted, value in overrides.items():
        section, field = dotted.split("__")
        raw.setdefault(section, {})[field] = value
    return raw


def _carry_with_slip(
    raw: dict, robot: int, dx: float, dy: float = 0.0, *, moves_fsm: bool = True
) -> None:
    s = scenario_from_dict(raw)
    c = Composition(s)
    g = s.world.goal
    assert g is not None
    end = c.send_goal((g.x, g.y, g.yaw))
    slip_tick = round(0.4 * end / s.model.T)
    ticks = math.ceil((end + 6.0) / s.model.T)
    com_feet, in_support, fsm = [], [], []
    for k in range(ticks):
        if k == slip_tick:
            c.world.apply(SlipCmd(robot=robot, dx=dx, dy=dy))
        rec = c.tick()
        in_support.append(all(r.zmp_in_support for r in rec.truth.robots))
        assert not rec.truth.collision, f"collision on tick {k}"
        com_feet.append(
            max(
                math.dist(r.com[:2], np.mean(np.array(r.feet)[:, :2], axis=0))
                for r in rec.truth.robots
            )
        )
        fsm.append(tuple(st.fsm_state for st in rec.states.values()))
    table = c.world.truth().table
    assert math.dist(table[:2], (g.x, g.y)) < 0.05, table
    assert abs(wrap_angle(table[2] - g.yaw)) < 0.05, table
    assert all(in_support), f"ZMP out of support on {in_support.count(False)} ticks"
    normal = max(com_feet[:slip_tick])
    assert max(com_feet[slip_tick:]) <= normal + 0.01, (max(com_feet[slip_tick:]), normal)
    assert fsm[-1] == (1, 1), fsm[-1]
    if moves_fsm:
        assert any(f != (1, 1) for f in fsm[slip_tick:]), "the slip never moved the FSM"


def test_an_unknown_table_mass_and_a_3_cm_slip_with_tight_thresholds_are_recovered() -> None:
    """Issue 17's minimal case: table 0.5 kg, model 0.3 kg, ε1 = −4 mm, hysteresis 1 mm,
    robot 2 slips 3 cm back at 40 % of the walk."""
    raw = _room(**{"fsm__eps1": -0.004, "fsm__hysteresis": 0.001})
    raw["world"]["table"]["mass"] = 0.5
    _carry_with_slip(raw, robot=2, dx=-0.03)


def test_the_papers_heaviest_payload_unknown_and_a_slip_toward_the_partner_are_recovered() -> None:
    """2.23 kg on the table, the model knowing 0.3 kg (its rest Δx_c* is on eq. 20's bound),
    default thresholds, robot 1 slips 3 cm forward (toward robot 2)."""
    raw = _room(**{"world__payload": 2.23})
    _carry_with_slip(raw, robot=1, dx=0.03)


def test_a_slip_across_the_carrying_axis_under_an_unknown_load_leaves_the_table_on_heading() -> (
    None
):
    """Robot 2 slips 3 cm sideways carrying 2 kg the model does not know: the table turned
    0.07 rad against the goal's heading until both robots stepped half of it back."""
    _carry_with_slip(_room(**{"world__payload": 2.0}), robot=2, dx=0.0, dy=0.03, moves_fsm=False)


def test_a_diagonal_slip_of_the_follower_is_closed_along_and_across_the_axis() -> None:
    _carry_with_slip(_room(**{"world__payload": 1.5}), robot=1, dx=0.02, dy=-0.02)


def test_the_default_scenario_still_starts_in_sync() -> None:
    """The separation estimate does not disturb a run without faults: FSM state 1 only."""
    s = load_scenario()
    c = Composition(s)
    g = s.world.goal
    assert g is not None
    c.send_goal((g.x, g.y, g.yaw))
    for _ in range(1200):
        rec = c.tick()
        assert all(st.fsm_state == 1 for st in rec.states.values())
