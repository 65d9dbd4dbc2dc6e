"""The pair's separation as the MPC's state has it against the separation through the table.

The MPC's state holds each robot's CoM in that robot's own odometric frame: the frame a
robot's base is commanded in and its odometry measures in. A slip moves a robot and its feet
in the world without moving that frame, so neither its odometry nor the MPC's prediction
sees it; odometry drift adds a slow offset of the same kind. The torsos' relative position
measured through the table by closed-loop kinematics (eqs. 21-22,
:func:`common.geometry.torso_offset_in_object_frame`) sees both.

:class:`SeparationOffset` estimates δ = (robot 2 − robot 1 in the MPC's state) − (the same
measured through the table), m, in the carrying-axis frame (along, lateral). It treats δ
as the MPC's state treats each robot's own innovation (section 8.1.2): a sudden change
larger than ``mpc.jump_threshold`` is a detected relative position error and enters at
once; the rest is tracked with time constant ``mpc.drift_time_constant``.

The coupled model (eqs. 8-14) and the Δx_c bounds (eq. 20) are about the real arms between
the real torsos, so :class:`~services.central_mpc.controller.CentralMpc` solves with each
robot's state and ZMP reference shifted by ±δ/2 along the axis frame (the coupling then
sees the measured Δx_c) and shifts the commands back into the robots' own frames.
"""

from __future__ import annotations

import math

import numpy as np

from common.arrays import Array
from common.config import MpcConfig
from common.filters import low_pass, low_pass_gain


class SeparationOffset:
    """δ, m, carrying-axis frame (along, lateral); call :meth:`update` once per solve.

    Args:
        cfg: the MPC's section (``jump_threshold``, m; ``drift_time_constant``, s).
        T: control period, s.
    """

    def __init__(self, cfg: MpcConfig, T: float) -> None:
        self.jump_threshold = cfg.jump_threshold
        self.gain = low_pass_gain(T, cfg.drift_time_constant)
        self.delta: Array = np.zeros(2)
        self.jumps: list[tuple[float, Array]] = []
        """(sim time s, change m) of every detected relative position error."""

    def update(self, predicted: Array, measured: Array, t: float) -> Array:
        """δ after the separation ``predicted`` by the MPC's state and the one ``measured``
        through the table (robot 2 − robot 1, along and across the axis, m) at sim time t."""
        innovation = (np.asarray(predicted, dtype=float) - measured) - self.delta
        if math.hypot(*innovation) > self.jump_threshold:
            self.delta = self.delta + innovation
            self.jumps.append((t, innovation.copy()))
        else:
            self.delta = low_pass(self.delta, self.delta + innovation, self.gain)
        return self.delta
