"""A DCM stabilizer through the ankles: the desired CoP from the DCM error, applied as a
shift of the stance feet's centre of pressure in the feed-forward (services.robot_agent.g1
.feedforward).

ξ = c + ċ / ω (ω = √(g / z_c)); p_d = p_ref + (1 + k / ω)(ξ − ξ_ref) gives ξ̇ − ξ̇_ref =
−k (ξ − ξ_ref) for a LIPM whose CoP reaches p_d. The shift p_d − p_ref, scaled by the
ankle gain, is clipped to ``limit``; the errors are taken relative to the stance feet (the
real footholds against the planned ones), so footholds that land off the plan are not an
error of the CoM. Positions m, world frame.
"""

from __future__ import annotations

import numpy as np

from common.arrays import Array


class DcmStabilizer:
    """DCM feedback on one G1.

    Args:
        omega: the LIPM's natural frequency ω, 1/s.
        gain: the DCM gain k, 1/s.
        ankle_gain: the share of p_d − p_ref the ankles apply (0: off).
        limit: the largest CoP shift, m.
    """

    def __init__(self, omega: float, gain: float, ankle_gain: float, limit: float = 0.02) -> None:
        self.omega = omega
        self.gain = gain
        self.ankle_gain = ankle_gain
        self.limit = limit

    def cop_shift(
        self, com: Array, com_vel: Array, com_ref: Array, com_vel_ref: Array, foot_offset: Array
    ) -> Array:
        """The stance feet's CoP shift, x, y, m: the DCM error of the estimated CoM (x, y) and
        velocity against the reference moved by ``foot_offset`` (real − planned footholds)."""
        xi = com[:2] + com_vel[:2] / self.omega
        xi_ref = com_ref[:2] + foot_offset + com_vel_ref[:2] / self.omega
        shift = self.ankle_gain * (1.0 + self.gain / self.omega) * (xi - xi_ref)
        return np.clip(shift, -self.limit, self.limit)
