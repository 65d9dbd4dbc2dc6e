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
  footstep list.
- Everything is deterministic: the noise of robot i at tick k is drawn from
  ``numpy.random.default_rng([seed, i, k])``, independent of how often sensors() is called.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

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
from common.robot_model import ARM_JOINTS
from services.simulator import faults as faults_mod
from services.simulator.feet import FootPose, foot_pose, split_by_side
from services.simulator.world import PAYLOAD_SIZE, build_model
from services.simulator.zmp import (
    convex_hull,
    foot_corners,
    inside_polygon,
    measured_zmp,
    split_normal_force,
)

FloatArray = npt.NDArray[np.float64]
SIDES = ("left", "right")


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
        """Back to the scenario's start: robots at their start poses, nominal arms, tick 0."""
        sc = self.scenario
        mujoco.mj_resetData(self.model, self.data)
        center = (sc.world.start.x, sc.world.start.y, sc.world.start.yaw)
        self._robots: dict[int, _RobotState] = {}
        for robot in pair.ROBOTS:
            x, y, yaw = pair.robot_pose(center, sc.model.L, robot)
            ri = self.index.robots[robot]
            self.data.qpos[ri.base_qpos] = (x, y, yaw)
            c, s = math.cos(yaw), math.sin(yaw)
            half = 0.5 * sc.gait.foot_separation
            rest = {
                "left": FootPose(x - s * half, y + c * half, 0.0, yaw, True),
                "right": FootPose(x + s * half, y - c * half, 0.0, yaw, True),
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
        for _ in range(settle):
            self._substep(self.time)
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
            st.com_ref = np.array(cmd.com, dtype=float)
            st.com_vel = np.array(cmd.com_vel, dtype=float)
            st.com_acc = np.array(cmd.com_acc, dtype=float)
            st.yaw_ref = float(cmd.yaw)
        for robot, cmd in arm_cmds.items():
            self._robots[robot].arm_targets.update(cmd.joint_targets)
        for robot, steps in footsteps.items():
            self._robots[robot].steps = split_by_side(list(steps))
        self._advance()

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
            st.rest = {
                side: FootPose(
                    f.x - st.slip_offset[0], f.y - st.slip_offset[1], 0.0, f.yaw, True
                )
                for side, f in st.feet.items()
            }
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
        noise and drift; foot forces = the support's normal force shared by the lever rule.
        """
        if robot not in pair.ROBOTS:
            raise ValueError(f"robot must be 1 or 2, got {robot!r}")
        st = self._robots[robot]
        if st.dropout_ticks > 0:
            return None
        sim = self.scenario.sim
        ri = self.index.robots[robot]
        rng = np.random.default_rng([sim.seed, robot, self._tick])
        res = sim.encoder_resolution
        q = {j: float(np.round(self.data.qpos[ri.arm_qpos[j]] / res) * res) for j in ARM_JOINTS}
        errors = {j: float(st.arm_targets[j] - q[j]) for j in ARM_JOINTS}
        acc = self.data.sensordata[ri.imu_acc : ri.imu_acc + 3] + rng.normal(0, sim.imu_noise, 3)
        gyro = self.data.sensordata[ri.imu_gyro : ri.imu_gyro + 3] + rng.normal(
            0, sim.gyro_noise, 3
        )
        base = self.data.qpos[ri.base_qpos]
        odo_xy = base[:2] - st.slip_offset + st.drift + rng.normal(0, sim.odometry_noise, 2)
        yaw = pair.wrap_angle(float(base[2]))
        forces = self._foot_forces(robot)
        noisy = {
            side: max(0.0, forces[side] + float(rng.normal(0, sim.foot_force_noise)))
            for side in SIDES
        }
        return Sensors(
            header=self._header(seq, sender),
            robot=robot,
            joint_positions=q,
            motor_position_errors=errors,
            imu_acc=[float(v) for v in acc],
            imu_gyro=[float(v) for v in gyro],
            odometry=[float(odo_xy[0]), float(odo_xy[1]), yaw],
            foot_forces=noisy,
        )

    def truth(self, seq: int = 0, sender: str = "simulator") -> Truth:
        """Ground truth of the current tick (for logs, plots and tests only)."""
        robots = [self._robot_truth(r) for r in pair.ROBOTS]
        tq = self.data.qpos[self.index.table_qpos : self.index.table_qpos + 7]
        w, x, y, z = tq[3:7]
        table_yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        return Truth(
            header=self._header(seq, sender),
            robots=robots,
            table=[float(tq[0]), float(tq[1]), float(table_yaw)],
            payload=self.payload,
            carried_mass=self._table_mass + self.payload,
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
            unknown = set(cmd.joint_targets) - set(ARM_JOINTS)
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
        for k in range(self.substeps):
            self._substep(t0 + (k + 1) * self.scenario.sim.physics_dt, t_end=t0 + self.T)
        self._tick += 1
        for robot, st in self._robots.items():
            if st.push_ticks > 0:
                st.push_ticks -= 1
            if st.dropout_ticks > 0:
                st.dropout_ticks -= 1
            self._accumulate_drift(robot, st)
        self.data.time = self.time
        self._finish_tick()

    def _substep(self, t: float, t_end: float | None = None) -> None:
        """Set feet, torso motors, arm servos and push for time t, then one mj_step."""
        sim = self.scenario.sim
        d = self.data
        for robot, st in self._robots.items():
            ri = self.index.robots[robot]
            # feet (kinematic), in the robot's own frame shifted by its slips
            for side, mocap in zip(SIDES, ri.feet, strict=True):
                f = foot_pose(st.steps[side], t, st.rest[side], sim.swing_height)
                dx, dy = st.slip_offset
                f = FootPose(f.x + dx, f.y + dy, f.z, f.yaw, f.contact)
                st.feet[side] = f
                d.mocap_pos[mocap] = (f.x, f.y, f.z)
                d.mocap_quat[mocap] = (math.cos(0.5 * f.yaw), 0.0, 0.0, math.sin(0.5 * f.yaw))
            # torso: PD + feed-forward on the reference extrapolated from the tick's end
            s = 0.0 if t_end is None else t - t_end
            ref = st.com_ref + st.com_vel * s + 0.5 * st.com_acc * s * s + st.slip_offset
            vref = st.com_vel + st.com_acc * s
            M = self.scenario.model.M
            w, z = sim.com_bandwidth, sim.com_damping_ratio
            q = d.qpos[ri.base_qpos]
            v = d.qvel[ri.base_dof]
            force = M * st.com_acc + M * w * w * (ref - q[:2]) + 2 * z * M * w * (vref - v[:2])
            I = self._yaw_inertia[robot]
            yaw_err = pair.wrap_angle(st.yaw_ref - float(q[2]))
            torque = I * w * w * yaw_err - 2 * z * I * w * v[2]
            d.ctrl[ri.base_act] = (force[0], force[1], torque)  # clipped by ctrlrange
            for joint in ARM_JOINTS:
                d.ctrl[ri.arm_act[joint]] = st.arm_targets[joint]
            d.xfrc_applied[ri.torso, :] = 0.0
            if st.push_ticks > 0:
                d.xfrc_applied[ri.torso, 0:2] = st.push
        mujoco.mj_step(self.model, d)

    def _finish_tick(self) -> None:
        """Recompute accelerations, sensors and constraint forces at the tick's state."""
        mujoco.mj_forward(self.model, self.data)
        mujoco.mj_rnePostConstraint(self.model, self.data)
        mujoco.mj_subtreeVel(self.model, self.data)
        for st in self._robots.values():
            feet = {
                side: foot_pose(st.steps[side], self.time, st.rest[side], 0.0)
                for side in SIDES
            }
            st.feet = {
                side: FootPose(
                    float(f.x + st.slip_offset[0]), float(f.y + st.slip_offset[1]), f.z, f.yaw,
                    f.contact,
                )
                for side, f in feet.items()
            }

    def _accumulate_drift(self, robot: int, st: _RobotState) -> None:
        ri = self.index.robots[robot]
        v = self.data.qvel[ri.base_dof[:2]]
        if float(np.hypot(*v)) > 1e-3:
            # a seeded, fixed drift direction per robot; magnitude per second of walking
            angle = np.random.default_rng([self.scenario.sim.seed, robot]).uniform(-np.pi, np.pi)
            st.drift += self.scenario.sim.odometry_drift * self.T * np.array(
                [math.cos(angle), math.sin(angle)]
            )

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

    def _point_acc(self, body: int) -> FloatArray:
        """Linear acceleration of a body's CoM, m/s², world, gravity removed."""
        res = np.zeros(6)
        mujoco.mj_objectAcceleration(self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, body, res, 0)
        return res[3:6] - np.array([0.0, 0.0, self.g])

    def _com_acc(self, robot: int) -> FloatArray:
        ri = self.index.robots[robot]
        masses = self.model.body_mass[ri.bodies]
        accs = np.array([self._point_acc(int(b)) for b in ri.bodies])
        return (masses[:, None] * accs).sum(axis=0) / masses.sum()

    def _hand_forces(self, robot: int) -> FloatArray:
        """Force the table exerts on each hand (left, right), N, world (constraint forces)."""
        ri = self.index.robots[robot]
        return np.array([self.data.cfrc_ext[h, 3:6] for h in ri.hands])

    def _torso_wrench(self, robot: int) -> tuple[FloatArray, FloatArray]:
        """External force on the torso and its moment about the torso CoM, world (eq. A.7).

        The arms act through the shoulder force/torque sensors (site frame, force exerted by
        the child (arm) on the torso is minus the reading: MuJoCo reports the force the parent
        exerts on the child); contacts and pushes come from cfrc_ext.
        """
        m, d = self.model, self.data
        ri = self.index.robots[robot]
        c = d.xipos[ri.torso]
        f_ext = np.zeros(3)
        tau_ext = np.zeros(3)
        sensors = zip(ri.shoulder_force, ri.shoulder_torque, ri.shoulder_sites, strict=True)
        for fa, ta, site in sensors:
            R = d.site_xmat[site].reshape(3, 3)
            f = -R @ d.sensordata[fa : fa + 3]
            tau = -R @ d.sensordata[ta : ta + 3]
            f_ext += f
            tau_ext += tau + np.cross(d.site_xpos[site] - c, f)
        # other external forces on the torso (push via xfrc_applied, obstacle contacts)
        ref = d.subtree_com[m.body_rootid[ri.torso]]
        f_other = d.cfrc_ext[ri.torso, 3:6]
        f_ext += f_other
        tau_ext += d.cfrc_ext[ri.torso, 0:3] + np.cross(ref - c, f_other)
        return f_ext, tau_ext

    def _zmp(self, robot: int) -> tuple[FloatArray, float]:
        ri = self.index.robots[robot]
        f_ext, tau_ext = self._torso_wrench(robot)
        return measured_zmp(
            float(self.model.body_mass[ri.torso]),
            self.data.xipos[ri.torso].copy(),
            self._point_acc(ri.torso),
            f_ext,
            tau_ext,
            self.g,
        )

    def _support(self, robot: int) -> FloatArray:
        g = self.scenario.gait
        corners = [
            foot_corners(f.x, f.y, f.yaw, g.foot_length, g.foot_width)
            for f in self._robots[robot].feet.values()
            if f.contact
        ]
        if not corners:
            return np.zeros((0, 2))
        return convex_hull(np.vstack(corners))

    def _foot_forces(self, robot: int) -> dict[str, float]:
        zmp, f_n = self._zmp(robot)
        feet = self._robots[robot].feet
        contact = [side for side in SIDES if feet[side].contact]
        shares = split_normal_force(
            -f_n, zmp, [np.array([feet[s].x, feet[s].y]) for s in contact]
        )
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
            com=[float(v) for v in d.subtree_com[ri.torso]],
            com_vel=[float(v) for v in d.subtree_linvel[ri.torso]],
            com_acc=[float(v) for v in self._com_acc(robot)],
            yaw=pair.wrap_angle(float(d.qpos[ri.base_qpos[2]])),
            hands=[[float(v) for v in d.site_xpos[s]] for s in ri.hand_sites],
            hand_force=[float(v) for v in self._hand_forces(robot).sum(axis=0)],
            zmp=[float(zmp[0]), float(zmp[1])],
            zmp_in_support=inside_polygon(zmp, hull),
            support_polygon=[[float(x), float(y)] for x, y in hull],
            feet=[[float(feet[s].x), float(feet[s].y), float(feet[s].yaw)] for s in SIDES],
        )

