"""The G1's base state from its own sensors: IMU orientation, joint encoders, foot loads.

No ground truth: the pelvis orientation is the IMU's, the joint angles the encoders', and the
pelvis position follows from the loaded feet, each anchored where it landed (a foot that
takes load is anchored at its leg-kinematics position from the base estimate of that tick;
the start anchors are the feet at the start pose). The CoM comes from Pinocchio on that
configuration, its velocity from its low-passed difference. The measured CoP is the loaded
ankles' F/T readings (flat feet): x = a_x + τ_y / f_z, y = a_y − τ_x / f_z per foot,
weighted by f_z. Positions m, world frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from common.arrays import Array
from common.g1.posture import joint_names, quat_wxyz_to_xyzw
from common.g1.readings import G1Readings
from services.robot_agent.g1.whole_body_ik import FOOT_FRAMES

LOAD_THRESHOLD = 40.0
"""A foot carrying more than this is on the floor, N."""

VELOCITY_SMOOTHING = 0.2
"""Weight of the newest CoM difference in the velocity low-pass (per tick)."""


@dataclass(frozen=True)
class BaseEstimate:
    """The estimated state at one tick."""

    q: Array
    """Pinocchio configuration (free flyer x y z, x y z w, joints)."""
    com: Array
    """CoM, m, world."""
    com_vel: Array
    """CoM velocity, m/s, world."""
    cop: Array | None
    """Measured centre of pressure x, y, m, world (None: no foot loaded)."""
    loads: dict[str, float]
    """Vertical load per foot, N."""


class LegImuEstimator:
    """Leg-kinematics and IMU state estimation of one G1.

    Args:
        model: the G1's Pinocchio model.
        feet: the ankle-roll frames' world positions at the start, per side, m.
        dt: the control period, s.
    """

    def __init__(self, model: pin.Model, feet: dict[str, Array], dt: float) -> None:
        self.model = model
        self.data = model.createData()
        self.dt = dt
        self.frames = {s: model.getFrameId(f) for s, f in FOOT_FRAMES.items()}
        self.anchors = {s: np.array(feet[s], dtype=float) for s in feet}
        self.floor_z = {s: float(feet[s][2]) for s in feet}
        self._loaded = set(feet)
        self._joint_q = [model.joints[model.getJointId(n)].idx_q for n in joint_names()]
        self._com_prev: Array | None = None
        self._com_vel = np.zeros(3)

    def update(self, r: G1Readings) -> BaseEstimate:
        """The estimate at the tick of readings ``r``."""
        m, d = self.model, self.data
        loads = {s: max(0.0, -float(r.ft_force[f"{s}_ankle"][2])) for s in self.anchors}
        q = pin.neutral(m)
        q[3:7] = quat_wxyz_to_xyzw(r.imu_quat)
        q[self._joint_q] = r.q
        pin.forwardKinematics(m, d, q)
        pin.updateFramePlacements(m, d)
        loaded = {s for s in self.anchors if loads[s] > LOAD_THRESHOLD}
        anchored = [s for s in loaded if s in self._loaded] or sorted(self._loaded)
        total = sum(loads[s] for s in anchored)
        weights = {s: (loads[s] / total if total > 1.0 else 1.0 / len(anchored)) for s in anchored}
        base = sum(
            weights[s] * (self.anchors[s] - d.oMf[self.frames[s]].translation) for s in anchored
        )
        for s in loaded - self._loaded:  # touchdown: anchor by leg kinematics
            self.anchors[s] = base + d.oMf[self.frames[s]].translation
            self.anchors[s][2] = self.floor_z[s]
        self._loaded = loaded or self._loaded
        q[:3] = base
        com = pin.centerOfMass(m, d, q).copy()
        if self._com_prev is not None:
            diff = (com - self._com_prev) / self.dt
            self._com_vel = (1.0 - VELOCITY_SMOOTHING) * self._com_vel + VELOCITY_SMOOTHING * diff
        self._com_prev = com
        return BaseEstimate(
            q=q, com=com, com_vel=self._com_vel.copy(), cop=self._cop(r, loads), loads=loads
        )

    def _cop(self, r: G1Readings, loads: dict[str, float]) -> Array | None:
        points, forces = [], []
        for s, anchor in self.anchors.items():
            fz = loads[s]
            if fz <= 20.0:
                continue
            torque = r.ft_torque[f"{s}_ankle"]
            points.append((anchor[0] + torque[1] / fz, anchor[1] - torque[0] / fz))
            forces.append(fz)
        if not forces:
            return None
        return np.average(np.array(points), axis=0, weights=forces)
