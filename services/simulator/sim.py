"""The simulator core: one MuJoCo world stepped one control tick at a time. No bus, no I/O.

Usage (what services/simulator/service.py wires to Zenoh)::

    world = SimWorld(scenario)
    world.step(com_cmds, arm_cmds, footsteps)   # one tick T = ModelConfig.T
    world.sensors(1, seq=...)                   # Sensors | None (dropout)
    world.truth(seq=...)                        # Truth
    world.hold()                                # a tick with the robots holding still
    world.apply(fault)        # SlipCmd | PushCmd | PayloadCmd | DropoutCmd | ResetCmd

Conventions:

- ``ComCmd.com/com_vel/com_acc`` is the CoM state to reach at the END of the tick (x(k+1) of
  the MPC); inside the tick the reference is extrapolated backwards with vel/acc. The planar
  base tracks it with a force-limited PD plus acceleration feed-forward (M ẍ_ref).
- Commands persist: a robot missing from ``com_cmds`` keeps its last CoM reference (extrapolated
  by nothing: it stays), from ``arm_cmds`` its last joint targets, from ``footsteps`` its last
  footstep list; a new footstep list starts from where the feet are. ``end_steps(i)``: robot
  i finishes the step it is in and takes no other (its agent is gone);
  ``settle_references()``: the bases come to rest on their references (the MPC is gone).
- Everything is deterministic: the noise of robot i at tick k is drawn from
  ``numpy.random.default_rng([seed, i, k])``, independent of how often sensors() is called.

Performance (benchmarks/bench_sim.py, docs/benchmarks/bench_sim.md): the per-substep and
per-measurement code works on plain Python floats (``ndarray.tolist()``) rather than numpy on
2-3 element vectors, writes each MuJoCo array once per substep (one fancy-indexed assignment),
sets what is constant over a tick (arm servo targets, push) once per tick, and caches the ZMP
per tick (sensors() and truth() share it). The physics itself (10 substeps of mj_step) is
unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import mujoco
import numpy as np
import numpy.typing as npt

from common import pair
from common.config import Scenario
from common.messages import (
    ArmCmd,
    ComCmd,
    DropoutCmd,
    Footstep,
    Header,
    PayloadCmd,
    PushCmd,
    ResetCmd,
    RobotTruth,
    Sensors,
    SlipCmd,
    Truth,
)
from common.model import planned_rest_delta_xc
from common.robot_model import ARM_JOINTS
from services.simulator import faults as faults_mod
from services.simulator.feet import FootPose, foot_pose, split_by_side, steps_begun
from services.simulator.scene import PAYLOAD_SIZE, build_model
from services.simulator.zmp import (
    Vec2,
    Vec3,
    convex_hull,
    cross,
    foot_corners,
    inside_polygon,
    measured_zmp,
    split_normal_force,
)

FloatArray = npt.NDArray[np.float64]
SIDES = ("left", "right")
_ARM_SET = frozenset(ARM_JOINTS)
_NOISE_DRAWS = 10
"""Gaussian draws per robot and tick: IMU acc (3), gyro (3), odometry x, y (2), feet (2)."""


@dataclass
class _RobotState:
    """Mutable per-robot state of the simulator (targets, fault offsets, feet)."""

    com_ref: FloatArray
    """x, y at the end of the tick, m, world (robot's own frame, see slip)."""
    com_vel: FloatArray
    com_acc: FloatArray
    yaw_ref: float
    arm_targets: dict[str, float]
    steps: dict[str, list[Footstep]]
    rest: dict[str, FootPose]
    slip_offset: FloatArray = field(default_factory=lambda: np.zeros(2))
    """Sum of the slips: the robot's own frame is shifted by it in the world, m."""
    drift: FloatArray = field(default_factory=lambda: np.zeros(2))
    """Odometry drift accumulated, m."""
    push: FloatArray = field(default_factory=lambda: np.zeros(2))
    push_ticks: int = 0
    dropout_ticks: int = 0
    feet: dict[str, FootPose] = field(default_factory=dict)
    held: bool = False
    """Holding still since hold() (cleared by the next CoM command)."""
    commanded: bool = False
    """A CoM command was taken since the reset: ``com_ref`` is reported in the sensors."""


class _Drive(NamedTuple):
    """One robot's inputs over the current tick, as plain floats and ints, for _substep."""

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


class SimWorld:
    """Two robots, a table and obstacles in MuJoCo, stepped per control tick.

    Args:
        scenario: the run's configuration (world, model, gait, arm gains, sim section).
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.model, self.index = build_model(scenario)
        self.data = mujoco.MjData(self.model)
        self.T = scenario.model.T
        self.substeps = max(1, round(self.T / scenario.sim.physics_dt))
        self.g = scenario.model.g
        self._table_mass = float(self.model.body_subtreemass[self.index.table]) - float(
            self.model.body_mass[self.index.payload]
        )
        self._init_fast_indices()
        self._cache: dict[tuple[str, int], object] = {}
        """Measurements of the current state shared by sensors() and truth(); emptied by
        _finish_tick (after every change of the physics state: tick, slip, reset)."""
        self.reset()

    # -- public API ---------------------------------------------------------------------------

    @property
    def tick(self) -> int:
        """Control ticks done since reset."""
        return self._tick

    @property
    def time(self) -> float:
        """Simulation time of the current tick, s (tick · T)."""
        return self._tick * self.T

    @property
    def payload(self) -> float:
        """Mass on the table, kg."""
        return float(self.model.body_mass[self.index.payload])

    def reset(self) -> None:
        """Back to the scenario's start: the pair at rest at its start, nominal arms, tick 0."""
        sc = self.scenario
        mujoco.mj_resetData(self.model, self.data)
        center = (sc.world.start.x, sc.world.start.y, sc.world.start.yaw)
        # The pair starts at rest: feet L apart, CoMs leaning back by the rest Δx_c of the
        # carried mass, where the MPC holds a standing pair.
        lean = planned_rest_delta_xc(sc, self._table_mass + sc.world.payload)
        self._robots: dict[int, _RobotState] = {}
        for robot in pair.ROBOTS:
            fx, fy, yaw = pair.robot_pose(center, sc.model.L, robot)
            x, y, _ = pair.robot_pose(center, sc.model.L + lean, robot)
            ri = self.index.robots[robot]
            self.data.qpos[ri.base_qpos] = (x, y, yaw)
            c, s = math.cos(yaw), math.sin(yaw)
            half = 0.5 * sc.gait.foot_separation
            rest = {
                "left": FootPose(fx - s * half, fy + c * half, 0.0, yaw, True),
                "right": FootPose(fx + s * half, fy - c * half, 0.0, yaw, True),
            }
            self._robots[robot] = _RobotState(
                com_ref=np.array([x, y]),
                com_vel=np.zeros(2),
                com_acc=np.zeros(2),
                yaw_ref=yaw,
                arm_targets=dict.fromkeys(ARM_JOINTS, 0.0),
                steps={"left": [], "right": []},
                rest=rest,
                feet=dict(rest),
            )
        self._set_payload(sc.world.payload)
        self._pending = sorted(sc.world.faults, key=lambda f: f.at_s)
        self._tick = 0
        self._yaw_inertia = self._yaw_inertias()
        mujoco.mj_forward(self.model, self.data)
        # Let the arms take the table load before tick 0 (not counted in sim time).
        settle = round(sc.sim.settle_s / sc.sim.physics_dt)
        self._run_substeps([self.time] * settle, t_end=None)
        self.data.time = 0.0
        self._finish_tick()

    def step(
        self,
        com_cmds: dict[int, ComCmd] | None = None,
        arm_cmds: dict[int, ArmCmd] | None = None,
        footsteps: dict[int, list[Footstep]] | None = None,
    ) -> None:
        """Apply the commands of tick k and advance the physics to tick k + 1.

        Raises:
            ValueError: a command for an unknown robot, a command whose ``robot`` field does not
                match its key, an unknown arm joint or a non-finite value; nothing is changed.
        """
        com_cmds = com_cmds or {}
        arm_cmds = arm_cmds or {}
        footsteps = footsteps or {}
        self._check_commands(com_cmds, arm_cmds, footsteps)
        for robot, cmd in com_cmds.items():
            st = self._robots[robot]
            st.held = False
            st.commanded = True
            st.com_ref = np.array(cmd.com, dtype=float)
            st.com_vel = np.array(cmd.com_vel, dtype=float)
            st.com_acc = np.array(cmd.com_acc, dtype=float)
            st.yaw_ref = float(cmd.yaw)
        for robot, cmd in arm_cmds.items():
            self._robots[robot].arm_targets.update(cmd.joint_targets)
        for robot, steps in footsteps.items():
            st = self._robots[robot]
            # Where a foot goes when no step covers or precedes the time: where it is now.
            # From the reset pose instead, an empty list (a restarted agent's) put the feet
            # back at the start of the run.
            st.rest = self._feet_in_own_frame(st)
            st.steps = split_by_side(list(steps))
        self._advance()

    @staticmethod
    def _feet_in_own_frame(st: _RobotState) -> dict[str, FootPose]:
        """Each foot where it is now, on the ground, in the robot's own frame (slip removed)."""
        dx, dy = st.slip_offset.tolist()
        return {side: FootPose(f.x - dx, f.y - dy, 0.0, f.yaw, True) for side, f in st.feet.items()}

    def settle_references(self) -> None:
        """Each base's CoM reference moves to where its PD settles under the last command's
        velocity and acceleration feed-forward (``com + a/ω² + 2ζ·v/ω``), and those become
        zero: the same forces at the tick's end, the same braking, but a reference the base
        comes to rest on (what a base does whose commander, the MPC, is gone).

        Re-applying the last command instead held the base about 9 mm past the reported
        reference (``Sensors.com_reference``), so a restarted MPC, which continues from that
        reference, pulled both bases back by different amounts and RP_err left ε1.
        """
        sim = self.scenario.sim
        w, zeta = sim.com_bandwidth, sim.com_damping_ratio
        for st in self._robots.values():
            st.com_ref = st.com_ref + st.com_acc / (w * w) + 2.0 * zeta * st.com_vel / w
            st.com_vel = np.zeros(2)
            st.com_acc = np.zeros(2)

    def end_steps(self, robot: int) -> None:
        """Robot ``robot``'s agent is gone: it finishes the step it is in (a foot in the air
        lands) and takes no other, until new footsteps come."""
        st = self._robots[robot]
        st.steps = {side: steps_begun(st.steps[side], self.time) for side in SIDES}

    def hold(self) -> None:
        """One tick with both robots holding still (commands timed out).

        At the first hold() after a command, each CoM reference becomes the current torso
        position (zero velocity and acceleration) and the feet stay where they are, in
        contact; later hold() calls keep that reference. The arms keep their targets.
        """
        for robot, st in self._robots.items():
            if st.held:
                continue  # keep the reference taken when the hold began (no creeping)
            st.held = True
            ri = self.index.robots[robot]
            q = self.data.qpos[ri.base_qpos]
            st.com_ref = np.array(q[:2]) - st.slip_offset
            st.com_vel = np.zeros(2)
            st.com_acc = np.zeros(2)
            st.yaw_ref = float(q[2])
            st.rest = self._feet_in_own_frame(st)
            st.steps = {"left": [], "right": []}
        self._advance()

    def apply(self, fault: object) -> None:
        """Inject a fault (see services.simulator.faults); ValueError if it is not valid."""
        faults_mod.check(fault, self.scenario.sim)
        if isinstance(fault, ResetCmd):
            self.reset()
        elif isinstance(fault, SlipCmd):
            self._slip(fault.robot, np.array([fault.dx, fault.dy]))
        elif isinstance(fault, PushCmd):
            st = self._robots[fault.robot]
            st.push = np.array([fault.fx, fault.fy])
            st.push_ticks = max(1, round(fault.duration_s / self.T))
        elif isinstance(fault, PayloadCmd):
            self._set_payload(fault.mass)
        elif isinstance(fault, DropoutCmd):
            self._robots[fault.robot].dropout_ticks = fault.ticks

    def sensors(self, robot: int, seq: int = 0, sender: str = "simulator") -> Sensors | None:
        """What robot ``robot``'s hardware measures at the current tick; None during a dropout.

        Joint encoders are quantized to SimConfig.encoder_resolution; motor position errors are
        q_d − q (eq. 28) with the quantized q; IMU in the torso frame with seeded noise;
        odometry = the torso pose in the robot's own frame (a slip is not seen) with seeded
        noise and drift; foot forces = the support's normal force shared by the lever rule;
        the CoM reference the base holds, once it took a command (the robot's own setpoint,
        in its own frame: no slip or drift in it).
        """
        if robot not in pair.ROBOTS:
            raise ValueError(f"robot must be 1 or 2, got {robot!r}")
        st = self._robots[robot]
        if st.dropout_ticks > 0:
            return None
        sim = self.scenario.sim
        ri = self.index.robots[robot]
        d = self.data
        # One draw of standard normals, in the order imu_acc (3), imu_gyro (3), odometry (2),
        # left foot, right foot: the same stream as successive rng.normal(0, sigma, n) calls.
        z = np.random.default_rng([sim.seed, robot, self._tick]).standard_normal(_NOISE_DRAWS)
        z = z.tolist()
        res = sim.encoder_resolution
        q_list = (np.round(d.qpos[self._arm_qpos[robot]] / res) * res).tolist()
        q = dict(zip(ARM_JOINTS, q_list, strict=True))
        targets = st.arm_targets
        errors = {j: targets[j] - qj for j, qj in zip(ARM_JOINTS, q_list, strict=True)}
        a, gy = ri.imu_acc, ri.imu_gyro
        acc = d.sensordata[a : a + 3].tolist()
        gyro = d.sensordata[gy : gy + 3].tolist()
        s_acc, s_gyro, s_odo = sim.imu_noise, sim.gyro_noise, sim.odometry_noise
        b0 = self._base_qpos[robot]
        bx, by, byaw = d.qpos[b0 : b0 + 3].tolist()
        (sx, sy), (dx, dy) = st.slip_offset.tolist(), st.drift.tolist()
        forces = self._foot_forces(robot)
        s_ff = sim.foot_force_noise
        return Sensors(
            header=self._header(seq, sender),
            robot=robot,
            joint_positions=q,
            motor_position_errors=errors,
            imu_acc=[acc[i] + s_acc * z[i] for i in range(3)],
            imu_gyro=[gyro[i] + s_gyro * z[3 + i] for i in range(3)],
            odometry=[
                bx - sx + dx + s_odo * z[6],
                by - sy + dy + s_odo * z[7],
                pair.wrap_angle(byaw),
            ],
            foot_forces={
                "left": max(0.0, forces["left"] + s_ff * z[8]),
                "right": max(0.0, forces["right"] + s_ff * z[9]),
            },
            com_reference=st.com_ref.tolist() if st.commanded else None,
        )

    def truth(self, seq: int = 0, sender: str = "simulator") -> Truth:
        """Ground truth of the current tick (for logs, plots and tests only)."""
        robots = [self._robot_truth(r) for r in pair.ROBOTS]
        tq = self.data.qpos[self.index.table_qpos : self.index.table_qpos + 7].tolist()
        w, x, y, z = tq[3:7]
        table_yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        payload = self.payload
        return Truth(
            header=self._header(seq, sender),
            robots=robots,
            table=[tq[0], tq[1], table_yaw],
            payload=payload,
            carried_mass=self._table_mass + payload,
            collision=bool(self.data.ncon > 0),
            dropouts=[self._robots[r].dropout_ticks for r in pair.ROBOTS],
        )

    def launch_viewer(self) -> object:
        """Open MuJoCo's passive viewer on this world; call ``.sync()`` on it after each tick."""
        import mujoco.viewer  # only when asked: needs a display

        return mujoco.viewer.launch_passive(self.model, self.data)

    # -- stepping -----------------------------------------------------------------------------

    def _check_commands(
        self,
        com_cmds: dict[int, ComCmd],
        arm_cmds: dict[int, ArmCmd],
        footsteps: dict[int, list[Footstep]],
    ) -> None:
        for kind, cmds in (("com_cmd", com_cmds), ("arm_cmd", arm_cmds)):
            for robot, cmd in cmds.items():
                if robot not in pair.ROBOTS:
                    raise ValueError(f"{kind} for unknown robot {robot!r}")
                if cmd.robot != robot:
                    raise ValueError(f"{kind} keyed for robot {robot} carries robot {cmd.robot}")
        for robot, cmd in com_cmds.items():
            values = [*cmd.com, *cmd.com_vel, *cmd.com_acc, cmd.yaw]
            if len(cmd.com) != 2 or len(cmd.com_vel) != 2 or len(cmd.com_acc) != 2:
                raise ValueError(f"com_cmd of robot {robot}: com, com_vel, com_acc need 2 values")
            if not all(math.isfinite(v) for v in values):
                raise ValueError(f"com_cmd of robot {robot} has a non-finite value")
        for robot, cmd in arm_cmds.items():
            unknown = set(cmd.joint_targets) - _ARM_SET
            if unknown:
                raise ValueError(f"arm_cmd of robot {robot}: unknown joints {sorted(unknown)}")
            if not all(math.isfinite(v) for v in cmd.joint_targets.values()):
                raise ValueError(f"arm_cmd of robot {robot} has a non-finite target")
        for robot, steps in footsteps.items():
            if robot not in pair.ROBOTS:
                raise ValueError(f"footsteps for unknown robot {robot!r}")
            for s in steps:
                if not all(math.isfinite(v) for v in (s.x, s.y, s.yaw, s.t_start, s.t_end)):
                    raise ValueError(f"footsteps of robot {robot}: non-finite value")

    def _advance(self) -> None:
        while self._pending and self._pending[0].at_s <= self.time + 1e-9:
            self.apply(faults_mod.from_config(self._pending.pop(0)))
        t0 = self.time
        dt = self.scenario.sim.physics_dt
        self._run_substeps([t0 + (k + 1) * dt for k in range(self.substeps)], t_end=t0 + self.T)
        self._tick += 1
        for robot, st in self._robots.items():
            if st.push_ticks > 0:
                st.push_ticks -= 1
            if st.dropout_ticks > 0:
                st.dropout_ticks -= 1
            self._accumulate_drift(robot, st)
        self.data.time = self.time
        self._finish_tick()

    def _run_substeps(self, times: Sequence[float], t_end: float | None) -> None:
        """One mj_step per time in ``times`` (s), the inputs of the current tick held.

        MuJoCo's sensors are disabled meanwhile: nothing inside a tick reads them (the torso
        PD uses qpos/qvel), and _finish_tick computes them at the tick's end; the dynamics are
        the same with or without them.
        """
        self._apply_tick_inputs()
        opt = self.model.opt
        flags = int(opt.disableflags)
        opt.disableflags = flags | int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        try:
            for t in times:
                self._substep(t, t_end)
        finally:
            opt.disableflags = flags

    def _apply_tick_inputs(self) -> None:
        """Set what stays constant over a tick (arm servo targets, push force) and prepare
        the plain-float inputs of _substep.

        (MuJoCo never writes ctrl, mocap or xfrc_applied, so once per tick is the same as once
        per substep.)
        """
        d = self.data
        ctrl = d.ctrl.tolist()
        self._drives: list[_Drive] = []
        for robot, st in self._robots.items():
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
                _Drive(
                    qpos=self._base_qpos[robot],
                    dof=self._base_dof[robot],
                    act=int(ri.base_act[0]),
                    slip=(sx, sy),
                    com=(cx, cy),
                    vel=(vx, vy),
                    acc=(ax, ay),
                    yaw=float(st.yaw_ref),
                    inertia=self._yaw_inertia[robot],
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
            yaw_err = pair.wrap_angle(dr.yaw - qpos[q0 + 2])
            ctrl[a : a + 3] = (  # clipped by ctrlrange
                M * ax + kp * (ref_x - qpos[q0]) + kd * (vref_x - qvel[v0]),
                M * ay + kp * (ref_y - qpos[q0 + 1]) + kd * (vref_y - qvel[v0 + 1]),
                I * w * w * yaw_err - 2 * zeta * I * w * qvel[v0 + 2],
            )
        d.ctrl[:] = ctrl
        self._mocap_pos_view[:] = mocap_pos
        self._mocap_quat_view[:] = mocap_quat
        mujoco.mj_step(self.model, d)

    def _finish_tick(self) -> None:
        """Recompute accelerations, sensors and constraint forces at the tick's state."""
        mujoco.mj_forward(self.model, self.data)
        mujoco.mj_rnePostConstraint(self.model, self.data)
        mujoco.mj_subtreeVel(self.model, self.data)
        self._cache = {}
        t = self.time
        for st in self._robots.values():
            dx, dy = st.slip_offset.tolist()
            feet = {}
            for side in SIDES:
                f = foot_pose(st.steps[side], t, st.rest[side], 0.0)
                feet[side] = FootPose(f.x + dx, f.y + dy, f.z, f.yaw, f.contact)
            st.feet = feet

    def _accumulate_drift(self, robot: int, st: _RobotState) -> None:
        v0 = self._base_dof[robot]
        vx, vy = self.data.qvel[v0 : v0 + 2].tolist()
        if math.hypot(vx, vy) > 1e-3:
            # a seeded, fixed drift direction per robot; magnitude per second of walking
            st.drift += self._drift_step[robot]

    # -- faults -------------------------------------------------------------------------------

    def _slip(self, robot: int, delta: FloatArray) -> None:
        st = self._robots[robot]
        ri = self.index.robots[robot]
        self.data.qpos[ri.base_qpos[:2]] += delta
        st.slip_offset = st.slip_offset + delta
        self._finish_tick()

    def _set_payload(self, mass: float) -> None:
        m = self.model
        b = self.index.payload
        delta = mass - float(m.body_mass[b])
        m.body_mass[b] = mass
        m.body_inertia[b] = (2.0 / 3.0) * mass * PAYLOAD_SIZE**2
        # keep the compiled subtree masses consistent (used for subtree CoM)
        body = b
        while True:
            m.body_subtreemass[body] += delta
            if body == 0:
                break
            body = int(m.body_parentid[body])

    def _init_fast_indices(self) -> None:
        """Plain-int / index-array views of WorldIndex used on the hot path (every substep)."""
        m, sc = self.model, self.scenario
        self._base_qpos: dict[int, int] = {}
        """qpos address of each robot's x (y, yaw follow)."""
        self._base_dof: dict[int, int] = {}
        """dof address of each robot's x (y, yaw follow)."""
        self._arm_qpos: dict[int, npt.NDArray[np.intp]] = {}
        """qpos addresses of the arm joints, in ARM_JOINTS order."""
        self._arm_act: dict[int, npt.NDArray[np.intp]] = {}
        """Actuator ids of the arm servos, in ARM_JOINTS order."""
        self._robot_mass: dict[int, float] = {}
        """Mass of each robot's bodies (torso subtree), kg."""
        self._body_masses: dict[int, list[tuple[int, float]]] = {}
        """(body id, mass in kg) of each robot's bodies (constant: the payload is not one)."""
        self._hull_memo: dict[int, tuple[tuple[tuple[float, float, float], ...], list[Vec2]]] = {}
        """Last support polygon of each robot and the (x, y, yaw) of the feet it was made of."""
        self._drift_step: dict[int, FloatArray] = {}
        """Odometry drift added per walking tick, m (seeded, fixed direction per robot)."""
        for robot, ri in self.index.robots.items():
            q0, v0 = int(ri.base_qpos[0]), int(ri.base_dof[0])
            # build_model adds x, y, yaw on one body in order: consecutive addresses
            assert list(ri.base_qpos) == [q0, q0 + 1, q0 + 2]
            assert list(ri.base_dof) == [v0, v0 + 1, v0 + 2]
            a0 = int(ri.base_act[0])
            assert list(ri.base_act) == [a0, a0 + 1, a0 + 2]
            self._base_qpos[robot], self._base_dof[robot] = q0, v0
            self._arm_qpos[robot] = np.array([ri.arm_qpos[j] for j in ARM_JOINTS], dtype=np.intp)
            self._arm_act[robot] = np.array([ri.arm_act[j] for j in ARM_JOINTS], dtype=np.intp)
            self._robot_mass[robot] = float(m.body_mass[ri.bodies].sum())
            self._body_masses[robot] = list(
                zip(ri.bodies.tolist(), m.body_mass[ri.bodies].tolist(), strict=True)
            )
            angle = np.random.default_rng([sc.sim.seed, robot]).uniform(-np.pi, np.pi)
            self._drift_step[robot] = (
                sc.sim.odometry_drift * self.T * np.array([math.cos(angle), math.sin(angle)])
            )
        self._acc6 = np.zeros(6)
        """Output buffer of mj_objectAcceleration."""
        # flat views of MjData's mocap arrays (written with one slice assignment per substep)
        self._mocap_pos_view = self.data.mocap_pos.reshape(-1)
        self._mocap_quat_view = self.data.mocap_quat.reshape(-1)
        assert np.shares_memory(self._mocap_pos_view, self.data.mocap_pos)
        assert np.shares_memory(self._mocap_quat_view, self.data.mocap_quat)

    def _yaw_inertias(self) -> dict[int, float]:
        mujoco.mj_forward(self.model, self.data)
        full = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, full)
        return {
            r: float(full[ri.base_dof[2], ri.base_dof[2]]) for r, ri in self.index.robots.items()
        }

    # -- measurements -------------------------------------------------------------------------

    def _header(self, seq: int, sender: str) -> Header:
        return Header(stamp=self.time, tick=self._tick, sender=sender, seq=seq)

    def _point_acc(self, body: int) -> Vec3:
        """Linear acceleration of a body's CoM, m/s², world, gravity removed."""
        res = self._acc6
        mujoco.mj_objectAcceleration(self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, body, res, 0)
        ax, ay, az = res[3:6].tolist()
        return ax, ay, az - self.g

    def _com_acc(self, robot: int) -> Vec3:
        """Acceleration of the whole robot's CoM (mass-weighted over its bodies), m/s², world,
        gravity removed."""
        m, d, res, g = self.model, self.data, self._acc6, self.g
        body = mujoco.mjtObj.mjOBJ_BODY
        object_acc = mujoco.mj_objectAcceleration
        sx = sy = sz = 0.0
        for b, mass in self._body_masses[robot]:  # as _point_acc, inlined (11 bodies)
            object_acc(m, d, body, b, res, 0)
            _, _, _, ax, ay, az = res.tolist()
            sx, sy, sz = sx + mass * ax, sy + mass * ay, sz + mass * (az - g)
        total = self._robot_mass[robot]
        return sx / total, sy / total, sz / total

    def _hand_force(self, robot: int) -> Vec3:
        """Sum of the forces the table exerts on the two hands, N, world (constraint forces)."""
        cfrc = self.data.cfrc_ext
        h_left, h_right = self.index.robots[robot].hands
        left, right = cfrc[h_left, 3:6].tolist(), cfrc[h_right, 3:6].tolist()
        return left[0] + right[0], left[1] + right[1], left[2] + right[2]

    def _torso_wrench(self, robot: int) -> tuple[Vec3, Vec3]:
        """External force on the torso (N) and its moment about the torso CoM (N·m), world
        (eq. A.7).

        The arms act through the shoulder force/torque sensors (site frame, force exerted by
        the child (arm) on the torso is minus the reading: MuJoCo reports the force the parent
        exerts on the child); contacts and pushes come from cfrc_ext.
        """
        m, d = self.model, self.data
        ri = self.index.robots[robot]
        cx, cy, cz = d.xipos[ri.torso].tolist()
        sd = d.sensordata
        fx = fy = fz = 0.0
        tx = ty = tz = 0.0
        sensors = zip(ri.shoulder_force, ri.shoulder_torque, ri.shoulder_sites, strict=True)
        for fa, ta, site in sensors:
            R = d.site_xmat[site].tolist()  # row-major 3×3, site → world
            f = _neg_rotate(R, sd[fa : fa + 3].tolist())
            tau = _neg_rotate(R, sd[ta : ta + 3].tolist())
            px, py, pz = d.site_xpos[site].tolist()
            mx, my, mz = cross((px - cx, py - cy, pz - cz), f)
            fx, fy, fz = fx + f[0], fy + f[1], fz + f[2]
            tx, ty, tz = tx + (tau[0] + mx), ty + (tau[1] + my), tz + (tau[2] + mz)
        # other external forces on the torso (push via xfrc_applied, obstacle contacts)
        rx, ry, rz = d.subtree_com[m.body_rootid[ri.torso]].tolist()
        ox_t, oy_t, oz_t, ox, oy, oz = d.cfrc_ext[ri.torso].tolist()
        mx, my, mz = cross((rx - cx, ry - cy, rz - cz), (ox, oy, oz))
        f_ext = (fx + ox, fy + oy, fz + oz)
        tau_ext = (tx + (ox_t + mx), ty + (oy_t + my), tz + (oz_t + mz))
        return f_ext, tau_ext

    def _zmp(self, robot: int) -> tuple[Vec2, float]:
        """Measured ZMP (x, y), m, and f_n°, N (see zmp.measured_zmp); cached per tick."""
        key = ("zmp", robot)
        hit = self._cache.get(key)
        if hit is None:
            ri = self.index.robots[robot]
            f_ext, tau_ext = self._torso_wrench(robot)
            hit = self._cache[key] = measured_zmp(
                float(self.model.body_mass[ri.torso]),
                self.data.xipos[ri.torso].tolist(),
                self._point_acc(ri.torso),
                f_ext,
                tau_ext,
                self.g,
            )
        return hit  # type: ignore[return-value]

    def _support(self, robot: int) -> list[Vec2]:
        """Convex hull of the soles in contact, counter-clockwise, m, world.

        Memoized on the contact feet's poses: they change only when a foot lands or lifts.
        """
        key = tuple((f.x, f.y, f.yaw) for f in self._robots[robot].feet.values() if f.contact)
        memo = self._hull_memo.get(robot)
        if memo is not None and memo[0] == key:
            return memo[1]
        g = self.scenario.gait
        corners = [
            c for x, y, yaw in key for c in foot_corners(x, y, yaw, g.foot_length, g.foot_width)
        ]
        hull = convex_hull(corners)
        self._hull_memo[robot] = (key, hull)
        return hull

    def _foot_forces(self, robot: int) -> dict[str, float]:
        """Noise-free normal force per foot, N: the support's load split by the lever rule."""
        zmp, f_n = self._zmp(robot)
        feet = self._robots[robot].feet
        contact = [side for side in SIDES if feet[side].contact]
        shares = split_normal_force(-f_n, zmp, [(feet[s].x, feet[s].y) for s in contact])
        out = dict.fromkeys(SIDES, 0.0)
        out.update(zip(contact, shares, strict=True))
        return out

    def _robot_truth(self, robot: int) -> RobotTruth:
        d = self.data
        ri = self.index.robots[robot]
        zmp, _ = self._zmp(robot)
        hull = self._support(robot)
        feet = self._robots[robot].feet
        return RobotTruth(
            com=d.subtree_com[ri.torso].tolist(),
            com_vel=d.subtree_linvel[ri.torso].tolist(),
            com_acc=list(self._com_acc(robot)),
            yaw=pair.wrap_angle(float(d.qpos[self._base_qpos[robot] + 2])),
            hands=d.site_xpos[list(ri.hand_sites)].tolist(),
            hand_force=list(self._hand_force(robot)),
            zmp=list(zmp),
            zmp_in_support=inside_polygon(zmp, hull),
            support_polygon=[list(p) for p in hull],
            feet=[[float(feet[s].x), float(feet[s].y), float(feet[s].yaw)] for s in SIDES],
        )


def _neg_rotate(R: list[float], v: list[float]) -> Vec3:
    """−R v for a row-major 3×3 matrix R (9 floats) and a 3-vector v."""
    x, y, z = v
    return (
        -(R[0] * x + R[1] * y + R[2] * z),
        -(R[3] * x + R[4] * y + R[5] * z),
        -(R[6] * x + R[7] * y + R[8] * z),
    )
