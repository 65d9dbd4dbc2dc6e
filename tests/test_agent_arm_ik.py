"""Arm IK: both grip points reach a target 2 cm forward at their reference height and pitch,
and a converged solution is a fixed point."""

import numpy as np
import pinocchio as pin
import pytest

from common.robot_model import NOMINAL_Q
from services.robot_agent.arm_ik import ArmIk
from services.robot_agent.kinematics import ArmModel


@pytest.fixture(scope="module")
def arm():
    return ArmModel.from_mjcf()


def _forward(refs, dx):
    shift = np.array([dx, 0.0, 0.0])
    return tuple(pin.SE3(r.rotation, r.translation + shift) for r in refs)


def test_both_hands_reach_a_target_two_centimetres_forward(arm):
    q_ref = arm.q_from_dict(NOMINAL_Q)
    refs = tuple(p.copy() for p in arm.hand_poses(q_ref))
    q, converged = ArmIk(arm).solve(q_ref, _forward(refs, 0.02), iterations=50)
    assert converged
    for pose, ref in zip(arm.poses_at(q), refs, strict=True):
        assert pose.translation - ref.translation == pytest.approx([0.02, 0.0, 0.0], abs=1e-6)
        pitch = pin.log3(ref.rotation @ pose.rotation.T)[1]
        assert pitch == pytest.approx(0.0, abs=1e-6)


def test_a_converged_solution_is_returned_unchanged(arm):
    q_ref = arm.q_from_dict(NOMINAL_Q)
    targets = _forward(arm.hand_poses(q_ref), 0.01)
    ik = ArmIk(arm)
    q, _ = ik.solve(q_ref, targets, iterations=50)
    again, converged = ik.solve(q, targets, iterations=50)
    assert converged
    assert np.array_equal(again, q)
