"""Inverse-dynamics feed-forward of the G1's servos: the joint torques that make the desired
motion with the contact wrenches shared between the stance feet.

τ = RNEA(q, v, a) − Σ_s J_s,jointsᵀ w_s, where the stance feet's wrenches w_s (force, N,
and moment about the ankle-roll frame, N·m, world axes) carry the base's share of RNEA at
least cost ‖w‖² weighted by 1 / share: in double support a foot takes the share given
(from the planned ZMP). Without it the stance hip sags a few centimetres per step under
the position servos' compliance.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from common.arrays import Array
from services.robot_agent.g1.whole_body_ik import FOOT_FRAMES


class Feedforward:
    """Feed-forward torques on one G1.

    Args:
        model: the G1's Pinocchio model.
    """

    def __init__(self, model: pin.Model) -> None:
        self.model = model
        self.data = model.createData()
        self.frames = {s: model.getFrameId(f) for s, f in FOOT_FRAMES.items()}

    def torques(
        self,
        q: Array,
        v: Array,
        a: Array,
        shares: dict[str, float],
        cop_shift: Array | None = None,
    ) -> Array:
        """The 29 joint torques (N·m, model joint order) for configuration ``q``, velocity
        ``v`` and acceleration ``a`` with the stance feet of ``shares`` (side → share of the
        load, summing to 1). ``cop_shift`` (x, y, m, world) moves every stance foot's centre
        of pressure by that much (the ankle stabilizer)."""
        m, d = self.model, self.data
        tau = pin.rnea(m, d, q, v, a)
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        sides = sorted(shares)
        jac = {
            s: pin.getFrameJacobian(m, d, self.frames[s], pin.LOCAL_WORLD_ALIGNED) for s in sides
        }
        jb = np.hstack([jac[s][:, :6].T for s in sides])  # base rows: 6 × 6n
        w_inv = np.diag(np.concatenate([np.full(6, max(shares[s], 0.05)) for s in sides]))
        wrench = w_inv @ jb.T @ np.linalg.solve(jb @ w_inv @ jb.T, tau[:6])
        if cop_shift is not None:
            for i in range(len(sides)):
                fz = wrench[6 * i + 2]
                wrench[6 * i + 3] += cop_shift[1] * fz
                wrench[6 * i + 4] -= cop_shift[0] * fz
        joints = tau[6:].copy()
        for i, s in enumerate(sides):
            joints -= jac[s][:, 6:].T @ wrench[6 * i : 6 * i + 6]
        return joints
