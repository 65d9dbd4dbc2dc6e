"""Inverse kinematics of both 4-joint arms: hand position and pitch (section 8.2.1).

Damped least squares (Gauss-Newton) on each arm, targets are hand poses in the torso frame
(m, rad). The task is the grip point's position and the hand's pitch: a 4-joint arm cannot
hold a full 6-D pose, and position plus pitch are what keep the grip points in a plane
parallel to the floor. Roll and yaw of the hand are left free.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from common.arrays import Array, IndexArray
from services.robot_agent.kinematics import ArmModel

TASK_ROWS = (0, 1, 2, 4)
"""Rows of a 6×nq hand Jacobian the IK controls: linear xyz and the pitch (about y)."""


class ArmIk:
    """The IK of one robot's arms; holds the Jacobian index sets of its :class:`ArmModel`.

    Args:
        arm: the arms' kinematic model (its ``data`` is the IK's scratch space).
        damping: λ of the damped system (JJᵀ + λI) Δ = e, m² (dimensionless for the pitch row).
    """

    def __init__(self, arm: ArmModel, damping: float = 1e-6) -> None:
        self.arm = arm
        self.damping = damping
        self._index: tuple[tuple[IndexArray, ...], ...] = tuple(
            np.ix_(TASK_ROWS, cols) for cols in arm.arm_joints
        )
        """Per arm, the (task rows, arm columns) ``np.ix_`` of its hand Jacobian."""

    def solve(
        self,
        q_init: Array,
        targets: tuple[pin.SE3, pin.SE3],
        iterations: int,
        tolerance: float = 1e-7,
    ) -> tuple[Array, bool]:
        """Joint positions (rad) putting each hand at its target position and pitch, and
        whether they converged (every task error below ``tolerance``, m and rad).

        Both arms at once (their joints are disjoint), at most ``iterations`` steps from
        ``q_init``, each step clipped to the joint limits. One kinematics pass per step: the
        Jacobians reuse the forward kinematics of the error check
        (:meth:`ArmModel.jacobians_at_last_poses`), and both arms' 4×4 damped systems are
        solved in one batched call.
        """
        arm = self.arm
        q = np.array(q_init, dtype=float)
        cols = arm.arm_joints
        t_pos = [t.translation for t in targets]
        t_rot = [t.rotation for t in targets]
        reg = self.damping * np.eye(4)
        err = np.empty((2, 4))
        Js = np.empty((2, 4, 4))
        for _ in range(iterations):
            poses = arm.poses_at(q)
            for side, pose in enumerate(poses):
                err[side, :3] = t_pos[side] - pose.translation
                err[side, 3] = pin.log3(t_rot[side] @ pose.rotation.T)[1]
            if float(np.abs(err).max()) < tolerance:
                return q, True  # warm-started: usually converged after one or two steps
            jacs = arm.jacobians_at_last_poses()
            for side in range(2):
                Js[side] = jacs[side][self._index[side]]
            JsT = Js.transpose(0, 2, 1)
            lam = np.linalg.solve(Js @ JsT + reg, err[:, :, None])
            dq = JsT @ lam
            for side in range(2):
                q[list(cols[side])] += dq[side, :, 0]
            np.clip(q, arm.lower, arm.upper, out=q)
        return q, False
