"""The pair's separation through the table against the MPC's state (central_mpc/separation.py).

A slip moves a robot without moving its odometric frame, so only the measurement through the
table (eqs. 21-22) sees it; the MPC then solves its coupled model (eqs. 8-14, bounds eq. 20)
on the real separation, with the commands still in each robot's own frame.
"""

from __future__ import annotations

import numpy as np
import pytest

from common.config import load_scenario
from common.geometry import se2, se2_inv, se2_params
from common.messages import Footstep
from services.central_mpc.controller import CentralMpc
from services.central_mpc.separation import SeparationOffset

SCENARIO = load_scenario()
L = SCENARIO.model.L


def _object_poses(separation: float) -> tuple:
    """The table's pose in each torso frame (eq. 21) for torsos ``separation`` m apart along
    x, robot 1 facing +x, robot 2 facing −x, the table midway."""
    torsos = ((-0.5 * separation, 0.0, 0.0), (0.5 * separation, 0.0, np.pi))
    return tuple(se2_params(se2_inv(se2(*t))) for t in torsos)


def _feet(x: float) -> list[Footstep]:
    return [
        Footstep(x=x, y=y, yaw=0.0, side=side, t_start=0.0, t_end=100.0)
        for side, y in (("left", 0.05), ("right", -0.05))
    ]


def test_the_separation_offset_follows_the_measurement_with_its_time_constant() -> None:
    cfg = SCENARIO.mpc
    T = SCENARIO.model.T
    est = SeparationOffset(cfg, T)
    slip = np.array([-0.03, 0.01])
    gain = T / (cfg.separation_time_constant + T)
    assert est.update(slip, np.zeros(2)) == pytest.approx(gain * slip)
    for _ in range(round(10 * cfg.separation_time_constant / T)):
        est.update(slip, np.zeros(2))
    assert est.delta == pytest.approx(slip, abs=1e-5)


def test_the_mpc_solves_on_the_separation_measured_through_the_table() -> None:
    """Robot 2 slipped 3 cm toward robot 1: its odometry and the MPC's state keep the pair
    where it was, the table says 3 cm closer. δ converges to the slip, Δx_c of the plan to
    the measured one, and the commands move smoothly (no step when the slip shows)."""
    mpc = CentralMpc(SCENARIO.model, SCENARIO.mpc, SCENARIO.gait)
    com1, com2 = np.array([0.0, 0.0]), np.array([L, 0.0])
    feet1, feet2 = _feet(0.0), _feet(L)
    T = SCENARIO.model.T
    out = mpc.step(com1, com2, feet1, feet2, 0.3, 0.0, object_poses=_object_poses(L))
    before = out.plan.delta_xc
    previous = [c.com for c in out.commands]
    for k in range(1, round(10 * SCENARIO.mpc.separation_time_constant / T)):
        state = [c.com for c in out.commands]  # the bases track the commands
        slipped = _object_poses(float(np.linalg.norm(state[1] - state[0])) - 0.03)
        out = mpc.step(*state, feet1, feet2, 0.3, k * T, object_poses=slipped)
        for cmd, com in zip(out.commands, previous, strict=True):
            assert np.linalg.norm(cmd.com - com) < 1e-3  # no step in the commands
        previous = [c.com for c in out.commands]
    assert mpc.separation.delta[0] == pytest.approx(0.03, abs=1e-4)
    # The plan's Δx_c is the real one: the state's separation less the slip.
    assert out.plan.delta_xc == pytest.approx(
        float(np.linalg.norm(state[1] - state[0])) - 0.03 - L, abs=1e-3
    )
    assert before == pytest.approx(0.0, abs=1e-3)


def test_without_a_table_measurement_the_separation_is_left_as_it_is() -> None:
    mpc = CentralMpc(SCENARIO.model, SCENARIO.mpc, SCENARIO.gait)
    com1, com2 = np.array([0.0, 0.0]), np.array([L, 0.0])
    mpc.step(com1, com2, _feet(0.0), _feet(L), 0.3, 0.0, object_poses=(None, _object_poses(L)[1]))
    assert mpc.separation.delta == pytest.approx([0.0, 0.0])


def test_commands_carry_the_rest_separation_of_the_mass_the_model_carries() -> None:
    from common.model import planned_rest_delta_xc

    mpc = CentralMpc(SCENARIO.model, SCENARIO.mpc, SCENARIO.gait)
    com1, com2 = [0.0, 0.0], [L, 0.0]
    cmds = mpc.stand(com1, com2, 0.0, mass=1.13)
    assert mpc.sagittal.m0 == pytest.approx(1.13)
    assert [c.rest_delta_xc for c in cmds] == pytest.approx(
        [planned_rest_delta_xc(SCENARIO, 1.13)] * 2
    )
    assert cmds[0].to_message(_header()).rest_delta_xc == cmds[0].rest_delta_xc


def _header():
    from common.messages import Header

    return Header(stamp=0.0, tick=0, sender="central_mpc", seq=0)


def _object_poses_2d(offset: tuple[float, float]) -> tuple:
    """The table's pose in each torso frame for robot 2's torso at ``offset`` (x, y, m) from
    robot 1's, both facing along x toward each other (robot 1 +x, robot 2 −x)."""
    torsos = ((0.0, 0.0, 0.0), (offset[0], offset[1], np.pi))
    mid = se2(0.5 * offset[0], 0.5 * offset[1], 0.0)
    return tuple(se2_params(se2_inv(se2(*t)) @ mid) for t in torsos)


def test_a_slip_across_the_axis_asks_each_robot_to_step_half_of_it_back() -> None:
    """Robot 2 slipped 3 cm to +y: the table says so, the odometry does not. Robot 1 is
    asked to step 1.5 cm to +y and robot 2 1.5 cm to −y, across the real line (the real
    pair back on its plan's line), and the torso yaws follow the real line meanwhile, not
    the state's."""
    mpc = CentralMpc(SCENARIO.model, SCENARIO.mpc, SCENARIO.gait)
    com1, com2 = np.array([0.0, 0.0, 0.0]), np.array([L, 0.0, np.pi])
    T = SCENARIO.model.T
    out = None
    for k in range(round(10 * SCENARIO.mpc.separation_time_constant / T)):
        out = mpc.step(
            com1, com2, _feet(0.0), _feet(L), 0.3, k * T, object_poses=_object_poses_2d((L, 0.03))
        )
    assert out is not None
    aside = [c.step_offset for c in out.commands]
    theta = np.arctan2(0.03, L)  # the real line, across which the steps move
    normal = np.array([-np.sin(theta), np.cos(theta)])
    assert aside[0] @ normal == pytest.approx(0.015, abs=2e-4)
    assert aside[1] @ normal == pytest.approx(-0.015, abs=2e-4)
    assert out.commands[0].yaw == pytest.approx(theta, abs=1e-3)
    assert out.commands[0].to_message(_header()).step_offset == pytest.approx(aside[0].tolist())


def test_a_slip_along_the_axis_asks_each_robot_to_step_half_of_delta_back() -> None:
    """Robot 2 slipped 3 cm toward robot 1: each robot is asked to step half of δ's part
    along the axis away from its partner (robot 1 −δ/2, robot 2 +δ/2), however small, so
    the real feet part by what the slip closed (docs/architecture.md, "Slips, loads and
    the separation")."""
    mpc = CentralMpc(SCENARIO.model, SCENARIO.mpc, SCENARIO.gait)
    com1, com2 = np.array([0.0, 0.0, 0.0]), np.array([L, 0.0, np.pi])
    T = SCENARIO.model.T
    for k in range(round(10 * SCENARIO.mpc.separation_time_constant / T)):
        out = mpc.step(
            com1, com2, _feet(0.0), _feet(L), 0.3, k * T, object_poses=_object_poses(L - 0.03)
        )
    delta = mpc.separation.delta
    assert delta[0] > 0.01  # the state's separation exceeds the real one (open loop: less the
    # separation the state planned meanwhile, which these fixed odometry readings do not follow)
    offsets = [c.step_offset for c in out.commands]
    assert offsets[0] == pytest.approx([-0.5 * delta[0], 0.0], abs=1e-9)
    assert offsets[1] == pytest.approx([0.5 * delta[0], 0.0], abs=1e-9)


def test_a_lateral_offset_within_the_deadband_moves_no_step() -> None:
    mpc = CentralMpc(SCENARIO.model, SCENARIO.mpc, SCENARIO.gait)
    com1, com2 = np.array([0.0, 0.0, 0.0]), np.array([L, 0.0, np.pi])
    small = 0.9 * SCENARIO.mpc.step_aside_deadband
    T = SCENARIO.model.T
    for k in range(round(10 * SCENARIO.mpc.separation_time_constant / T)):
        out = mpc.step(
            com1, com2, _feet(0.0), _feet(L), 0.3, k * T, object_poses=_object_poses_2d((L, small))
        )
    theta = out.commands[0].yaw  # the carrying axis the MPC solved in
    normal = np.array([-np.sin(theta), np.cos(theta)])
    assert all(c.step_offset @ normal == pytest.approx(0.0, abs=1e-12) for c in out.commands)


def _header():
    from common.messages import header

    return header(0.0, 0, "central_mpc", 0)
