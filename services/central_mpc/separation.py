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
the synchronization FSM (Fig. 7) and the steps toward :func:`step_offsets` close a slip's
gap within a few steps, while an MPC that took the whole stretch of the arms into its
model at once would lean the pair back against it and open the gap further first.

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
from common.geometry import Pose2, relative_pose
from common.pair import from_axis_frame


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


def measured_separation(object_poses: tuple[Pose2, Pose2], yaw1: float) -> Array:
    """Robot 2's torso minus robot 1's through the table, m, world axes: robot 2's torso in
    robot 1's torso frame (eq. 22, from the table's pose in each torso frame, eq. 21),
    turned by robot 1's yaw ``yaw1`` (rad; odometry measures it without drift)."""
    rx, ry, _ = relative_pose(*object_poses)
    c, s = math.cos(yaw1), math.sin(yaw1)
    return np.array([c * rx - s * ry, s * rx + c * ry])


def step_offsets(delta_axis: Array, theta: float, deadband: float) -> tuple[Array, Array]:
    """Each robot's step offset that undoes δ, m, world: robot 1 −δ/2, robot 2 +δ/2, so
    the real feet are back where the plan has them relative to each other (δ, the offset
    between the frames, stays, and so does the offset of every later step).

    ``delta_axis`` is δ in the carrying-axis frame of θ (rad): (along, across), m.

    - Along the axis: the whole of δ's part. At rest the coupled model (eqs. 8-14) puts the
      CoMs 1/(1 − a1 − a2) times as far apart as the feet (about 2.8 with section 8.1's
      parameters), so a slip of the feet shows in RP_err magnified, and an FSM that closed
      RP_err with as much footstep offset would overshoot by that factor. δ measures the
      feet's offset itself (a slip moves a robot and its feet together), so stepping it
      back restores the rest separation exactly; no deadband, so the small slips the
      FSM's thresholds do not see are not magnified into ones they do.
    - Across the axis: δ's part beyond ``deadband`` (m), which turns the table against its
      heading by about δ⊥ / L and which nothing along the axis undoes.
    """
    along, across = float(delta_axis[0]), float(delta_axis[1])
    if abs(across) <= deadband:
        across = 0.0
    half = from_axis_frame(np.array([0.5 * along, 0.5 * across]), theta)
    return -half, half
