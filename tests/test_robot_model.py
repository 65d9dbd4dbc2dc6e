"""robot.xml is one model for MuJoCo and Pinocchio; the servo gains give the stated stiffness."""

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from common.config import ArmConfig
from common.robot_model import (
    ARM_JOINTS,
    HAND_SITES,
    HANDS,
    NOMINAL_HAND,
    ROBOT_XML,
    TOTAL_MASS,
    Z_C,
    hand_stiffness_along_axis,
    servo_gains,
)


@pytest.fixture(scope="module")
def models():
    mj = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
    pm = pin.buildModelFromMJCF(str(ROBOT_XML))
    return mj, mujoco.MjData(mj), pm, pm.createData()


def _random_q(mj, rng):
    lo, hi = mj.jnt_range[:, 0], mj.jnt_range[:, 1]
    return rng.uniform(lo, hi)


def test_joint_names_and_order_agree(models):
    mj, _, pm, _ = models
    assert [mj.joint(i).name for i in range(mj.njnt)] == list(ARM_JOINTS)
    assert list(pm.names)[1:] == list(ARM_JOINTS)


def test_total_mass_and_com_at_torso_frame(models):
    mj, d, _, _ = models
    mujoco.mj_resetData(mj, d)
    mujoco.mj_forward(mj, d)
    torso = mj.body("torso").id
    assert mj.body_subtreemass[torso] == pytest.approx(TOTAL_MASS, abs=1e-9)
    # whole-robot CoM at the torso frame, z_c above the floor (sub-micrometre)
    np.testing.assert_allclose(d.subtree_com[torso], [0.0, 0.0, Z_C], atol=1e-6)
    for hand, site in zip(HANDS, HAND_SITES, strict=True):
        local = np.array(NOMINAL_HAND[hand]) + np.array([0.0, 0.0, Z_C])
        np.testing.assert_allclose(d.site_xpos[mj.site(site).id], local, atol=1e-9)


def test_gravity_torques_and_hand_poses_match_pinocchio(models):
    """Pinocchio's universe is the torso frame (it drops the root body's offset)."""
    mj, d, pm, pd = models
    rng = np.random.default_rng(4)
    frames = {h: pm.getFrameId(h, pin.FrameType.BODY) for h in HANDS}
    for _ in range(20):
        q = _random_q(mj, rng)
        d.qpos[:] = q
        d.qvel[:] = 0.0
        mujoco.mj_forward(mj, d)
        g_pin = pin.computeGeneralizedGravity(pm, pd, q)
        # both engines, same file: equal to rounding (1e-9 N·m)
        np.testing.assert_allclose(d.qfrc_bias, g_pin, atol=1e-9)
        pin.framesForwardKinematics(pm, pd, q)
        for hand, fid in frames.items():
            np.testing.assert_allclose(
                pd.oMf[fid].translation,
                d.xpos[mj.body(hand).id] - d.xpos[mj.body("torso").id],
                atol=1e-9,
            )
            np.testing.assert_allclose(
                pd.oMf[fid].rotation, d.xmat[mj.body(hand).id].reshape(3, 3), atol=1e-9
            )


def test_servo_gains_give_the_configured_hand_stiffness():
    for k in (50.0, 100.0):
        gains = servo_gains(ArmConfig(hand_stiffness=k))
        assert hand_stiffness_along_axis(gains) == pytest.approx(k, rel=1e-9)
        assert gains["l_shoulder_pitch"].kp == ArmConfig().servo_kp


def test_too_stiff_hands_are_rejected():
    with pytest.raises(ValueError, match="stiffer"):
        servo_gains(ArmConfig(hand_stiffness=5000.0))


def test_hand_stiffness_matches_mujoco_jacobian(models):
    """Cartesian stiffness from the MJCF Jacobian at q = 0 equals the lever-arm formula."""
    mj, d, _, _ = models
    mujoco.mj_resetData(mj, d)
    mujoco.mj_forward(mj, d)
    gains = servo_gains(ArmConfig())
    jac = np.zeros((3, mj.nv))
    mujoco.mj_jacSite(mj, d, jac, None, mj.site("l_hand_site").id)
    kp = np.array([gains[j].kp for j in ARM_JOINTS])
    compliance = (jac / kp) @ jac.T  # per arm, m/N
    assert 2.0 / compliance[0, 0] == pytest.approx(ArmConfig().hand_stiffness, rel=1e-6)
    # the hand lean decouples a vertical load from the carrying axis (C_xz ≈ 0)
    assert abs(compliance[0, 2]) < 0.02 * compliance[0, 0]
