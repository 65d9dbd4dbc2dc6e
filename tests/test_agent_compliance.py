"""Arm compliance (Fig. 15): a steady pull makes the hand target yield with the configured
stiffness; with the controller off the target stays at the reference."""

import msgspec
import numpy as np
import pytest

from common.config import ArmConfig, EstimatorConfig
from common.robot_model import NOMINAL_Q, servo_gains
from services.robot_agent.compliance import ArmCompliance, q_reference
from services.robot_agent.force import ForceObserver, hand_force_least_squares, motor_torques
from services.robot_agent.kinematics import ArmModel

DT = 1.0 / 60.0


@pytest.fixture(scope="module")
def arm():
    return ArmModel.from_mjcf()


def run_pull(arm, cfg, pull_x, ticks=180):
    """Arms track their targets (q = q_target), the table pulls each hand by pull_x/2 (N)."""
    gains = servo_gains(cfg)
    kp = np.array([gains[n].kp for n in arm.joint_names])
    comp = ArmCompliance(arm, cfg, kp, DT, q_reference(arm, NOMINAL_Q))
    obs = ForceObserver(EstimatorConfig(), DT)
    f_ext = np.array([pull_x / 2, 0.0, -1.5, pull_x / 2, 0.0, -1.5])  # + table weight
    for _ in range(ticks):
        q = comp.q_target.copy()
        arm.forward(q)
        jl, jr = arm.hand_jacobians(q)
        tau = arm.gravity(q) - jl[:3].T @ f_ext[:3] - jr[:3].T @ f_ext[3:]
        err = tau / kp
        obs.update(hand_force_least_squares(motor_torques(err, kp), arm.gravity(q), jl, jr, 1e-6))
        comp.update(q, err, obs.x, float(obs.output()[0]))
    return comp


def test_steady_pull_yields_with_configured_stiffness(arm):
    cfg = ArmConfig()
    pull = 1.0  # N: within hand_range at 50 N/m (2 cm)
    comp = run_pull(arm, cfg, pull)
    # 3 s ≫ the 0.1 s lag: the offset is at its static value, c = K_ff + Kp2 Kp1 ℓ² / 2K.
    assert comp.offset == pytest.approx(pull * comp.static_compliance(), rel=0.01)
    # With the default gains that is the configured apparent stiffness within 10 %.
    assert pull / comp.offset == pytest.approx(cfg.stiffness, rel=0.1)
    # The IK really moved the grip points forward, at constant height (plane ∥ floor).
    for pose, ref in zip(arm.hand_poses(comp.q_target), comp.hand_refs, strict=True):
        assert pose.translation[0] - ref.translation[0] == pytest.approx(comp.offset, abs=1e-4)
        assert pose.translation[2] == pytest.approx(ref.translation[2], abs=1e-4)


def test_pull_the_other_way_yields_backward(arm):
    comp = run_pull(arm, ArmConfig(), -1.0)
    assert comp.offset < -0.015


def test_controller_off_holds_the_reference(arm):
    cfg = msgspec.structs.replace(ArmConfig(), enabled=False)
    comp = run_pull(arm, cfg, 1.0)
    assert comp.offset == 0.0
    assert np.allclose(comp.q_target, comp.q_ref, atol=1e-9)


def test_offset_is_limited_to_the_hand_range(arm):
    cfg = ArmConfig()
    comp = run_pull(arm, cfg, 5.0)  # would be 10 cm at 50 N/m
    assert comp.offset == pytest.approx(cfg.hand_range, rel=1e-3)


def test_small_pull_inside_both_deadbands_does_not_move_the_hands(arm):
    comp = run_pull(arm, ArmConfig(), 0.1)  # 0.1 N < force_threshold, q_e < q_e_threshold
    assert comp.offset == 0.0
