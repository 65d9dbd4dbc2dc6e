"""Kinematics (Pinocchio vs MuJoCo) and the relative pose through the table (eqs. 21-22)."""

import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from common.geometry import relative_pose, se2, se2_inv, se2_params
from common.pair import robot_pose
from common.robot_model import ROBOT_XML
from services.robot_agent.kinematics import (
    ArmModel,
    GripGeometry,
    hand_errors,
    hands_midpoint,
    object_pose,
    rotation_angle,
    rp_error,
)

TABLE = 0.6


@pytest.fixture(scope="module")
def arm():
    return ArmModel.from_mjcf()


def test_pinocchio_hand_poses_match_mujoco_for_random_arms(arm):
    model = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    torso = model.body("torso").id
    for _ in range(20):
        q = rng.uniform(-0.4, 0.4, arm.nq)
        for i, name in enumerate(arm.joint_names):
            data.qpos[model.joint(name).qposadr[0]] = q[i]
        mujoco.mj_kinematics(model, data)
        T_hl, T_hr = arm.hand_poses(q)
        for pose, site in zip((T_hl, T_hr), ("l_hand", "r_hand"), strict=True):
            p_world = data.body(site).xpos - data.xpos[torso]
            p_torso = data.xmat[torso].reshape(3, 3).T @ p_world
            assert np.allclose(pose.translation, p_torso, atol=1e-9)


def place_robot(arm, q, table_world, robot):
    """True torso world pose of a robot whose hands (at q) grip the table's end (geometry)."""
    T_hl, T_hr = arm.hand_poses(q)
    x, y, th = table_world
    axis = np.array([math.cos(th), math.sin(th)])
    # The robot's grip line must be perpendicular to the axis at the table's end.
    end = np.array([x, y]) + (-1 if robot == 1 else 1) * 0.5 * TABLE * axis
    faces = th if robot == 1 else th + math.pi
    mid = 0.5 * (T_hl.translation[:2] + T_hr.translation[:2])
    lat = T_hl.translation[:2] - T_hr.translation[:2]
    yaw_grip_in_torso = math.atan2(lat[1], lat[0]) - math.pi / 2  # normal to the grip line
    yaw = faces - yaw_grip_in_torso
    c, s = math.cos(yaw), math.sin(yaw)
    pos = end - np.array([[c, -s], [s, c]]) @ mid
    return float(pos[0]), float(pos[1]), yaw


def test_relative_pose_through_table_equals_truth_for_random_arms(arm):
    rng = np.random.default_rng(42)
    for _ in range(25):
        table = (rng.uniform(0, 3), rng.uniform(0, 3), rng.uniform(-math.pi, math.pi))
        q1 = rng.uniform(-0.3, 0.3, arm.nq)
        q2 = rng.uniform(-0.3, 0.3, arm.nq)
        w1, w2 = place_robot(arm, q1, table, 1), place_robot(arm, q2, table, 2)
        ob1 = object_pose(*arm.hand_poses(q1), GripGeometry(TABLE, 1))
        ob2 = object_pose(*arm.hand_poses(q2), GripGeometry(TABLE, 2))
        truth = se2_params(se2_inv(se2(*w1)) @ se2(*w2))
        est = relative_pose(ob1, ob2)
        assert np.allclose(est[:2], truth[:2], atol=1e-9)
        assert math.cos(est[2] - truth[2]) == pytest.approx(1.0, abs=1e-12)
        # The other agent's view is the inverse.
        back = relative_pose(ob2, ob1)
        assert np.allclose(se2(*back) @ se2(*est), np.eye(3), atol=1e-9)


def test_rp_error_is_distance_along_axis_minus_L_and_same_for_both_agents(arm):
    q = np.zeros(arm.nq)
    L = 0.8
    table = (1.0, 2.0, 0.7)
    ob1 = object_pose(*arm.hand_poses(q), GripGeometry(TABLE, 1))
    ob2 = object_pose(*arm.hand_poses(q), GripGeometry(TABLE, 2))
    # Nominal posture: torsos exactly where common.pair puts them.
    assert np.allclose(place_robot(arm, q, table, 1), robot_pose(table, L, 1), atol=1e-9)
    assert rp_error(1, ob1, ob2, L) == pytest.approx((0.0, 0.0), abs=1e-9)
    # Robot 2's torso slipped 2 cm toward the table: its hands sit 2 cm further back.
    shifted = tuple(
        pin.SE3(p.rotation, p.translation + np.array([-0.02, 0.0, 0.0])) for p in arm.hand_poses(q)
    )
    ob2c = object_pose(*shifted, GripGeometry(TABLE, 2))
    for robot, (own, other) in ((1, (ob1, ob2c)), (2, (ob2c, ob1))):
        along, lateral = rp_error(robot, own, other, L)
        assert along == pytest.approx(-0.02, abs=1e-9)
        assert lateral == pytest.approx(0.0, abs=1e-9)


def test_hand_errors_vanish_at_reference_and_measure_a_shift(arm):
    q = np.zeros(arm.nq)
    ref = hands_midpoint(*arm.hand_poses(q))
    R_e, P_e = hand_errors(ref, ref)
    assert rotation_angle(R_e) == pytest.approx(0.0, abs=1e-12)
    assert np.allclose(P_e, 0.0)
    assert np.allclose(ref.translation, [0.10, 0.0, -0.065], atol=1e-9)  # x_href = 0.1 m
    q2 = q.copy()
    q2[arm.joint_names.index("l_wrist_pitch")] = 0.2
    q2[arm.joint_names.index("r_wrist_pitch")] = 0.2
    R_e, P_e = hand_errors(hands_midpoint(*arm.hand_poses(q2)), ref)
    assert rotation_angle(R_e) == pytest.approx(0.2, abs=1e-9)
    # The grip point hangs r = (rx, 0, rz) below the wrist (robot.xml); rotating it by 0.2 rad
    # about y moves it by rx (cos − 1) + rz sin along x.
    rx, _, rz = arm.model.frames[arm.hand_frames[0]].placement.translation
    assert P_e[0] == pytest.approx(-(rx * (math.cos(0.2) - 1) + rz * math.sin(0.2)), abs=1e-9)
