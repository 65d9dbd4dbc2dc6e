"""G1 configurations: the standing posture, and q between MuJoCo and Pinocchio.

MuJoCo's free joint is [x y z, qw qx qy qz], Pinocchio's [x y z, qx qy qz qw]; the joint
angles are mapped by name (the URDF's joint names in both), never by index. Angles in rad,
positions in m, world frame (z up, floor z = 0).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pinocchio as pin

from common.arrays import Array
from common.g1.mujoco_model import FEET, FOOT_CENTRE, FOOT_SIZE, FREE_JOINT
from common.g1.source import actuated_joints

STANDING: dict[str, float] = {
    "left_hip_pitch_joint": -0.25,
    "left_knee_joint": 0.55,
    "left_ankle_pitch_joint": -0.30,
    "right_hip_pitch_joint": -0.25,
    "right_knee_joint": 0.55,
    "right_ankle_pitch_joint": -0.30,
    "left_shoulder_pitch_joint": 0.2,
    "left_shoulder_roll_joint": 0.2,
    "left_elbow_joint": 0.9,
    "right_shoulder_pitch_joint": 0.2,
    "right_shoulder_roll_joint": -0.2,
    "right_elbow_joint": 0.9,
}
"""The standing (and walking) posture: knees bent, arms slightly forward; other joints 0."""


def joint_names() -> tuple[str, ...]:
    """The 29 actuated joints, URDF order."""
    return tuple(j.name for j in actuated_joints())


def standing_angles() -> Array:
    """The standing posture's joint angles in :func:`joint_names` order, rad."""
    return np.array([STANDING.get(name, 0.0) for name in joint_names()])


def quat_wxyz_to_xyzw(q: Array) -> Array:
    """MuJoCo's w x y z quaternion as Pinocchio's x y z w."""
    return np.array([q[1], q[2], q[3], q[0]])


def quat_xyzw_to_wxyz(q: Array) -> Array:
    """Pinocchio's x y z w quaternion as MuJoCo's w x y z."""
    return np.array([q[3], q[0], q[1], q[2]])


def yaw_quat_wxyz(yaw: float) -> Array:
    """Rotation by ``yaw`` about z, w x y z."""
    return np.array([math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)])


class QposMap:
    """Where one robot's free joint and joint angles sit in a MuJoCo scene's qpos / qvel.

    Args:
        model: the compiled scene.
        prefix: the robot's name prefix (``common.g1.mujoco_model.prefix``).
    """

    def __init__(self, model: mujoco.MjModel, prefix: str) -> None:
        free = model.joint(prefix + FREE_JOINT)
        self.base_qpos = int(free.qposadr[0])
        """Index of x in qpos (then y z, qw qx qy qz)."""
        self.base_qvel = int(free.dofadr[0])
        """Index of the linear velocity in qvel (world frame, then angular in the body frame)."""
        self.prefix = prefix
        """The robot's name prefix."""
        names = joint_names()
        self.joint_qpos = np.array([int(model.joint(prefix + n).qposadr[0]) for n in names])
        """qpos index per joint, :func:`joint_names` order."""
        self.joint_qvel = np.array([int(model.joint(prefix + n).dofadr[0]) for n in names])
        """qvel index per joint."""
        self.actuators = np.array([int(model.actuator(prefix + n).id) for n in names])
        """Actuator index per joint."""

    def to_pinocchio(self, qpos: Array, pin_model: pin.Model) -> Array:
        """This robot's configuration as Pinocchio's q (free flyer x y z w)."""
        q = pin.neutral(pin_model)
        b = self.base_qpos
        q[:3] = qpos[b : b + 3]
        q[3:7] = quat_wxyz_to_xyzw(qpos[b + 3 : b + 7])
        for name, adr in zip(joint_names(), self.joint_qpos, strict=True):
            q[pin_model.joints[pin_model.getJointId(name)].idx_q] = qpos[adr]
        return q


def standing_pelvis_height(model: mujoco.MjModel, qmap: QposMap, angles: Array) -> float:
    """Pelvis height (m) that puts the lower of the two soles on the floor, at ``angles``."""
    data = mujoco.MjData(model)
    data.qpos[qmap.base_qpos + 3] = 1.0
    data.qpos[qmap.joint_qpos] = angles
    mujoco.mj_kinematics(model, data)
    lowest = math.inf
    for body_name in FEET.values():
        bid = int(model.body(qmap.prefix + body_name).id)
        centre = data.xpos[bid] + data.xmat[bid].reshape(3, 3) @ np.array(FOOT_CENTRE)
        lowest = min(lowest, centre[2] - 0.5 * FOOT_SIZE[2])
    return -lowest


def standing_qpos(
    model: mujoco.MjModel, qmap: QposMap, x: float, y: float, yaw: float, qpos: Array
) -> None:
    """Write into ``qpos`` the robot standing in :data:`STANDING` with its pelvis above
    (x, y) (m, world), heading ``yaw`` (rad), soles on the floor."""
    angles = standing_angles()
    b = qmap.base_qpos
    qpos[b : b + 3] = (x, y, standing_pelvis_height(model, qmap, angles))
    qpos[b + 3 : b + 7] = yaw_quat_wxyz(yaw)
    qpos[qmap.joint_qpos] = angles
