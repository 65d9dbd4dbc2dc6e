"""The pair's separation as the MPC's state has it against the separation through the table.

The MPC's state holds each robot's CoM in that robot's own odometric frame: the frame a
robot's base is commanded in and its odometry measures in. A slip moves a robot and its feet
in the world without moving that frame, so neither its odometry nor the MPC's prediction
sees it. The torsos' relative position measured through the table by closed-loop kinematics
(eqs. 21-22, :func:`common.geometry.relative_pose`) does.

:class:`SeparationOffset` estimates δ = (robot 2 − robot 1 in the MPC's state) − (the same
measured through the table), m, in world axes: an offset between two robots' own frames is
a world vector (a slip's), which stays put while the pair turns. δ follows the measurement
through a low-pass of time constant ``mpc.separation_time_constant``, a slip included:
the synchronization FSM (Fig. 7) closes a slip's gap with its steps within a few of them,
while an MPC that took the whole stretch of the arms into its model at once would lean
the pair back against it and open the gap further first.

The coupled model (eqs. 8-14) and the Δx_c bounds (eq. 20) are about the real arms between
the real torsos, so :class:`~services.central_mpc.controller.CentralMpc` solves with each
robot's state and ZMP reference shifted by ±δ/2 along the axis frame (the coupling then
sees the measured Δx_c) and shifts the commands back into the robots' own frames.
"""

from __future__ import annotations

import numpy as np

from common.arrays import Array
from common.config import MpcConfig
from common.filters import low_pass, low_pass_gain


class SeparationOffset:
    """δ, m, world axes (x, y); call :meth:`update` once per solve.

    Args:
        cfg: the MPC's section (``separation_time_constant``, s).
        T: control period, s.
    """

    def __init__(self, cfg: MpcConfig, T: float) -> None:
        self.gain = low_pass_gain(T, cfg.separation_time_constant)
        self.delta: Array = np.zeros(2)

    def update(self, predicted: Array, measured: Array) -> Array:
        """δ after the separation ``predicted`` by the MPC's state and the one ``measured``
        through the table (robot 2 − robot 1, world axes, m)."""
        offset = np.asarray(predicted, dtype=float) - measured
        self.delta = low_pass(self.delta, offset, self.gain)
        return self.delta
