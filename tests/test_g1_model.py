"""The G1's MuJoCo and Pinocchio models agree: built from one URDF, they have the same mass,
the same joints and the same standing CoM."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from common.g1 import source

try:
    source.description_dir()
except source.G1Unavailable as exc:  # the guard only: run.py installs the g1 extra
    pytest.skip(str(exc), allow_module_level=True)

from common.g1 import mujoco_model, pinocchio_model, posture


def _standing() -> tuple[mujoco.MjModel, mujoco.MjData, posture.QposMap]:
    model = mujoco_model.mujoco_model(1)
    data = mujoco.MjData(model)
    qmap = posture.QposMap(model, mujoco_model.prefix(1))
    posture.standing_qpos(model, qmap, 0.3, -0.2, 0.5, data.qpos)
    mujoco.mj_forward(model, data)
    return model, data, qmap


def test_mujoco_and_pinocchio_weigh_the_same_33_34_kg():
    model = mujoco_model.mujoco_model(1)
    pelvis = model.body(mujoco_model.prefix(1) + "pelvis").id
    m_mj = float(model.body_subtreemass[pelvis])
    m_pin = pin.computeTotalMass(pinocchio_model.pinocchio_model())
    assert m_mj == pytest.approx(m_pin, abs=1e-9)
    assert m_mj == pytest.approx(33.34, abs=0.01)


def test_every_urdf_joint_has_a_force_limited_servo_and_a_pinocchio_joint():
    model = mujoco_model.mujoco_model(1)
    pin_model = pinocchio_model.pinocchio_model()
    joints = source.actuated_joints()
    assert len(joints) == 29
    for joint in joints:
        act = model.actuator(mujoco_model.prefix(1) + joint.name)
        assert act.forcerange.tolist() == [-joint.effort, joint.effort]
        assert pin_model.existJointName(joint.name)
    assert pin_model.nv == 6 + 29


def test_standing_com_is_0_68_m_high_in_both_models_and_the_soles_touch_the_floor():
    model, data, qmap = _standing()
    pin_model = pinocchio_model.pinocchio_model()
    q = qmap.to_pinocchio(data.qpos, pin_model)
    com_pin = pin.centerOfMass(pin_model, pin_model.createData(), q)
    com_mj = data.subtree_com[model.body(qmap.prefix + "pelvis").id]
    np.testing.assert_allclose(com_mj, com_pin, atol=1e-9)
    assert com_mj[2] == pytest.approx(0.68, abs=0.01)
    for side in ("left", "right"):
        sole = model.geom(f"{qmap.prefix}{side}_sole").id
        bottom = data.geom_xpos[sole][2] - mujoco_model.FOOT_SIZE[2] / 2
        assert bottom == pytest.approx(0.0, abs=1e-6)


def test_the_scene_has_the_imu_and_four_force_torque_sensors_per_robot():
    model = mujoco_model.mujoco_model(2)
    for robot in (1, 2):
        p = mujoco_model.prefix(robot)
        for name in ("imu_quat", "imu_gyro", "imu_acc"):
            assert model.sensor(p + name).dim[0] in (3, 4)
        for place in mujoco_model.FT_PLACES:
            assert model.sensor(f"{p}{place}_force").dim[0] == 3
            assert model.sensor(f"{p}{place}_torque").dim[0] == 3
