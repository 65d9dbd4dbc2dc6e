"""The base drive: what moves the robots within a tick, one MuJoCo substep at a time.

Each substep at time t (s):

- the feet (mocap bodies) go where their footsteps put them at t (:func:`feet.foot_pose`),
  in the robot's own frame shifted by its slips, m, rad, world;
- the planar base (x, y, yaw) tracks the CoM reference extrapolated back from the tick's end
  ``t_end`` with its velocity and acceleration (s = t − t_end ≤ 0):
  ``ref = com + v·s + a·s²/2``, by a force-limited PD plus acceleration feed-forward,
  ``F = M·a + M·ω²·(ref − q) + 2ζ·M·ω·(v_ref − q̇)`` (N, world; ω = ``sim.com_bandwidth``,
  ζ = ``sim.com_damping_ratio``, M = ``model.M``), and the yaw by a PD on the yaw inertia;
- one ``mj_step``.

What is constant over a tick (arm servo targets, push force) is set once per tick: MuJoCo
never writes ctrl, mocap or xfrc_applied, so once per tick equals once per substep. The
substep works on plain Python floats (``ndarray.tolist()``) and writes each MuJoCo array
with one slice assignment: on 2-3 element vectors that is several times faster than numpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import mujoco
import numpy as np

from common.arrays import IndexArray
from common.config import Scenario
from common.geometry import wrap_angle
from common.messages import Footstep
from common.robot_model import ARM_JOINTS
from services.simulator.feet import FootPose, foot_pose
from services.simulator.scene import WorldIndex, base_addresses
from services.simulator.state import SIDES, RobotState


class Drive(NamedTuple):
    """One robot's inputs over the current tick, as plain floats and ints, for a substep."""

    qpos: int
    """qpos address of the base x (y, yaw follow)."""
    dof: int
    """dof address of the base x (y, yaw follow)."""
    act: int
    """ctrl index of the x motor (y, yaw follow)."""
    slip: tuple[float, float]
    """Slip offset, m."""
    com: tuple[float, float]
    """CoM reference at the tick's end, m (robot's own frame)."""
    vel: tuple[float, float]
    """m/s."""
    acc: tuple[float, float]
    """m/s²."""
    yaw: float
    """Yaw reference, rad."""
    inertia: float
    """Yaw inertia of the base, kg·m²."""
    feet: tuple[tuple[list[Footstep], FootPose, int], ...]
    """(footsteps, rest pose, mocap id) of the left then the right foot."""


def yaw_inertias(model: mujoco.MjModel, data: mujoco.MjData, index: WorldIndex) -> dict[int, float]:
    """Each robot's yaw inertia at the current pose, kg·m² (the diagonal of the mass matrix
    at its yaw dof)."""
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    return {r: float(full[ri.base_dof[2], ri.base_dof[2]]) for r, ri in index.robots.items()}


class BaseDrive:
    """Drives both robots' bases, feet and arms through the substeps of a tick.

    Args:
        scenario: the run's configuration (model.M, sim gains and limits, swing height).
        model: the compiled scene.
        data: its state, written in place.
        index: the scene's element indices.
    """

    def __init__(
        self, scenario: Scenario, model: mujoco.MjModel, data: mujoco.MjData, index: WorldIndex
    ) -> None:
        self.scenario = scenario
        self.model = model
        self.data = data
        self.index = index
        self.yaw_inertia: dict[int, float] = {}
        """Yaw inertia of each base, kg·m² (set by the world at each reset)."""
        self._base_qpos: dict[int, int] = {}
        """qpos address of each robot's x (y, yaw follow)."""
        self._base_dof: dict[int, int] = {}
        """dof address of each robot's x (y, yaw follow)."""
        self._arm_act: dict[int, IndexArray] = {}
        """Actuator ids of the arm servos, in ARM_JOINTS order."""
        for robot, ri in index.robots.items():
            self._base_qpos[robot], self._base_dof[robot], _ = base_addresses(ri)
            self._arm_act[robot] = np.array([ri.arm_act[j] for j in ARM_JOINTS], dtype=np.intp)
        # flat views of MjData's mocap arrays (written with one slice assignment per substep)
        self._mocap_pos_view = data.mocap_pos.reshape(-1)
        self._mocap_quat_view = data.mocap_quat.reshape(-1)
        assert np.shares_memory(self._mocap_pos_view, data.mocap_pos)
        assert np.shares_memory(self._mocap_quat_view, data.mocap_quat)

    def run(
        self, robots: dict[int, RobotState], times: Sequence[float], t_end: float | None
    ) -> None:
        """One mj_step per time in ``times`` (s), the inputs of ``robots`` held over them.

        ``t_end`` is the time the CoM references are for (the tick's end, s); None: the
        references themselves at every substep (while settling).

        MuJoCo's sensors are disabled meanwhile: nothing inside a tick reads them (the torso
        PD uses qpos/qvel), and the world computes them at the tick's end; the dynamics are
        the same with or without them.
        """
        self._apply_tick_inputs(robots)
        opt = self.model.opt
        flags = int(opt.disableflags)
        opt.disableflags = flags | int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        try:
            for t in times:
                self._substep(t, t_end)
        finally:
            opt.disableflags = flags

    def _apply_tick_inputs(self, robots: dict[int, RobotState]) -> None:
        """Set what stays constant over a tick (arm servo targets, push force) and prepare
        the plain-float inputs of _substep."""
        d = self.data
        ctrl = d.ctrl.tolist()
        self._drives: list[Drive] = []
        for robot, st in robots.items():
            ri = self.index.robots[robot]
            targets = st.arm_targets
            for j, a in zip(ARM_JOINTS, self._arm_act[robot].tolist(), strict=True):
                ctrl[a] = targets[j]
            d.xfrc_applied[ri.torso, :] = 0.0
            if st.push_ticks > 0:
                d.xfrc_applied[ri.torso, 0:2] = st.push
            sx, sy = st.slip_offset.tolist()
            cx, cy = st.com_ref.tolist()
            vx, vy = st.com_vel.tolist()
            ax, ay = st.com_acc.tolist()
            self._drives.append(
                Drive(
                    qpos=self._base_qpos[robot],
                    dof=self._base_dof[robot],
                    act=int(ri.base_act[0]),
                    slip=(sx, sy),
                    com=(cx, cy),
                    vel=(vx, vy),
                    acc=(ax, ay),
                    yaw=float(st.yaw_ref),
                    inertia=self.yaw_inertia[robot],
                    feet=tuple(
                        (st.steps[side], st.rest[side], mocap)
                        for side, mocap in zip(SIDES, ri.feet, strict=True)
                    ),
                )
            )
        self._ctrl = ctrl
        self._mocap_pos = d.mocap_pos.reshape(-1).tolist()
        self._mocap_quat = d.mocap_quat.reshape(-1).tolist()

    def _substep(self, t: float, t_end: float | None = None) -> None:
        """Set feet and torso motors for time t (s), then one mj_step.

        The CoM reference at t is extrapolated back from the tick's end ``t_end`` (None: the
        reference itself, used while settling). Arms and push are set by _apply_tick_inputs.
        """
        sim = self.scenario.sim
        d = self.data
        swing = sim.swing_height
        M = self.scenario.model.M
        w, zeta = sim.com_bandwidth, sim.com_damping_ratio
        kp, kd = M * w * w, 2 * zeta * M * w  # same products as M·w²·e + 2ζ·M·w·ė
        s = 0.0 if t_end is None else t - t_end
        qpos = d.qpos.tolist()
        qvel = d.qvel.tolist()
        ctrl, mocap_pos, mocap_quat = self._ctrl, self._mocap_pos, self._mocap_quat
        for dr in self._drives:
            # feet (kinematic), in the robot's own frame shifted by its slips
            dx, dy = dr.slip
            for steps, rest, mocap in dr.feet:
                f = foot_pose(steps, t, rest, swing)
                i, j, h = 3 * mocap, 4 * mocap, 0.5 * f.yaw
                mocap_pos[i : i + 3] = (f.x + dx, f.y + dy, f.z)
                mocap_quat[j : j + 4] = (math.cos(h), 0.0, 0.0, math.sin(h))
            # torso: PD + feed-forward on the reference extrapolated from the tick's end
            (cx, cy), (vx, vy), (ax, ay) = dr.com, dr.vel, dr.acc
            ref_x = cx + vx * s + 0.5 * ax * s * s + dx
            ref_y = cy + vy * s + 0.5 * ay * s * s + dy
            vref_x, vref_y = vx + ax * s, vy + ay * s
            q0, v0, a = dr.qpos, dr.dof, dr.act
            I = dr.inertia
            yaw_err = wrap_angle(dr.yaw - qpos[q0 + 2])
            ctrl[a : a + 3] = (  # clipped by ctrlrange
                M * ax + kp * (ref_x - qpos[q0]) + kd * (vref_x - qvel[v0]),
                M * ay + kp * (ref_y - qpos[q0 + 1]) + kd * (vref_y - qvel[v0 + 1]),
                I * w * w * yaw_err - 2 * zeta * I * w * qvel[v0 + 2],
            )
        d.ctrl[:] = ctrl
        self._mocap_pos_view[:] = mocap_pos
        self._mocap_quat_view[:] = mocap_quat
        mujoco.mj_step(self.model, d)
