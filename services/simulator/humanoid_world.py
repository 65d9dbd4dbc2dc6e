"""Two Unitree G1 humanoids on their legs: the :class:`World` of ``[robot] model = "g1"``.

Each robot is the MuJoCo model of common.g1 (29 position servos, force-limited), standing
where the cart-table torso of the same scenario would (``common.pair.robot_pose`` of the
start pose and ``model.L``). No table yet: this world carries nothing.

Commands (per robot id, persisting like SimWorld's):

- ``ArmCmd.joint_targets``: servo targets of any of the 29 joints, rad, by URDF name;
- :meth:`HumanoidWorld.command_joints`: all targets at once plus a feed-forward torque (N·m),
  for an on-board controller in the same process; the servo applies
  k_p (q_d + τ_ff / k_p − q) − k_d q̇, clipped to the URDF effort;
- ``ComCmd`` and footsteps: kept and reported back in ``Sensors`` (a humanoid's own
  controller, not the hardware, turns them into joint targets).

Sensors: :meth:`readings` (common.g1.readings.G1Readings, every sensor) and the bus
:class:`~common.messages.Sensors` (encoders, servo errors, pelvis IMU, noisy pelvis odometry,
each sole's vertical force). Truth: the CoM, the measured ZMP = the soles' centre of
pressure (services.simulator.contact_cop), the support polygon = the hull of the contact
points, and ``fallen`` (pelvis below ``robot.fall_height`` or tilted beyond
``robot.fall_tilt``). Positions in m, angles in rad, world frame (z up, floor z = 0).
"""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np

from common import pair
from common.arrays import Array
from common.config import Scenario
from common.errors import Rejected
from common.g1 import mujoco_model as g1m
from common.g1.posture import standing_angles, standing_qpos
from common.g1.readings import G1Readings
from common.messages import (
    ArmCmd,
    ComCmd,
    DropoutCmd,
    Footstep,
    Header,
    PushCmd,
    ResetCmd,
    RobotTruth,
    Sensors,
    Truth,
)
from services.simulator import faults as faults_mod
from services.simulator.commands import check_commands
from services.simulator.contact_cop import SoleContacts, sole_contacts
from services.simulator.humanoid_robot import JOINTS, HumanoidRobot, tilt_of, yaw_of
from services.simulator.zmp import inside_polygon

_JOINT_SET = frozenset(JOINTS)
_JOINT_INDEX = {name: i for i, name in enumerate(JOINTS)}


class HumanoidWorld:
    """Two G1s in MuJoCo, stepped per control tick (see the module docstring).

    Args:
        scenario: the run's configuration (``model.T``, ``sim.physics_dt`` and noise,
            ``robot`` fall thresholds, ``world.start`` and ``model.L`` for the start poses).
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.model = copy.copy(g1m.mujoco_model(len(pair.ROBOTS)))
        self.model.opt.timestep = scenario.sim.physics_dt
        self.data = mujoco.MjData(self.model)
        self._T = scenario.model.T
        self.substeps = max(1, round(self._T / scenario.sim.physics_dt))
        """Physics steps per control tick."""
        self._robots = {r: HumanoidRobot(self.model, r) for r in pair.ROBOTS}
        self.reset()

    # -- the World protocol -------------------------------------------------------------------

    @property
    def T(self) -> float:
        """Control period, s."""
        return self._T

    @property
    def tick(self) -> int:
        """Control ticks done since the reset."""
        return self._tick

    @property
    def time(self) -> float:
        """Simulation time of the current tick, s (tick · T)."""
        return self._tick * self._T

    def reset(self) -> None:
        """Both G1s standing at rest in the standing posture at their start poses, tick 0."""
        sc = self.scenario
        mujoco.mj_resetData(self.model, self.data)
        start = sc.world.start
        for robot, rb in self._robots.items():
            x, y, yaw = pair.robot_pose((start.x, start.y, start.yaw), sc.model.L, robot)
            standing_qpos(self.model, rb.map, x, y, yaw, self.data.qpos)
            rb.targets = standing_angles()
            rb.torques = np.zeros(len(JOINTS))
            rb.com_cmd = None
            rb.footsteps = []
            rb.push_ticks = rb.dropout_ticks = 0
            self.set_servos(robot, on=True)
        self._pending = sorted(sc.world.faults, key=lambda f: f.at_s)
        self._tick = 0
        self._apply_controls()
        self._finish_tick()
        for rb in self._robots.values():
            rb.prev_com_vel = self.data.subtree_linvel[rb.pelvis].copy()
            rb.com_acc = np.zeros(3)

    def step(
        self,
        com_cmds: dict[int, ComCmd] | None = None,
        arm_cmds: dict[int, ArmCmd] | None = None,
        footsteps: dict[int, list[Footstep]] | None = None,
    ) -> None:
        """Apply the commands of tick k and advance to tick k + 1.

        Raises:
            Rejected: an unknown robot or joint, or a non-finite value; nothing is changed.
        """
        com_cmds = com_cmds or {}
        arm_cmds = arm_cmds or {}
        footsteps = footsteps or {}
        check_commands(com_cmds, arm_cmds, footsteps, joints=_JOINT_SET)
        for robot, cmd in com_cmds.items():
            self._robots[robot].com_cmd = cmd
        for robot, cmd in arm_cmds.items():
            rb = self._robots[robot]
            for name, value in cmd.joint_targets.items():
                rb.targets[_JOINT_INDEX[name]] = value
        for robot, steps in footsteps.items():
            self._robots[robot].footsteps = list(steps)
            self._robots[robot].steps_ended = False
        self._advance()

    def command_joints(self, robot: int, targets: Array, torques: Array | None = None) -> None:
        """Set robot ``robot``'s 29 servo targets (rad) and feed-forward torques (N·m, zero if
        None), :data:`JOINTS` order; they hold until the next command.

        Raises:
            Rejected: an unknown robot, wrong lengths or a non-finite value.
        """
        rb = self._robot(robot)
        targets = np.asarray(targets, dtype=float)
        torques = np.zeros(len(JOINTS)) if torques is None else np.asarray(torques, dtype=float)
        if targets.shape != (len(JOINTS),) or torques.shape != (len(JOINTS),):
            raise Rejected(f"robot {robot}: need {len(JOINTS)} targets and torques")
        if not (np.all(np.isfinite(targets)) and np.all(np.isfinite(torques))):
            raise Rejected(f"robot {robot}: non-finite joint command")
        rb.targets = targets.copy()
        rb.torques = torques.copy()

    def set_servos(self, robot: int, on: bool) -> None:
        """Switch robot ``robot``'s joint servos on (their gains) or off (limp joints)."""
        rb = self._robot(robot)
        rb.servos_on = on
        acts = rb.map.actuators
        base = g1m.mujoco_model(len(pair.ROBOTS))
        scale = 1.0 if on else 0.0
        self.model.actuator_gainprm[acts, 0] = scale * base.actuator_gainprm[acts, 0]
        self.model.actuator_biasprm[acts, 1:3] = scale * base.actuator_biasprm[acts, 1:3]

    def hold(self) -> None:
        """One tick with the servos holding their last targets, no feed-forward."""
        for rb in self._robots.values():
            rb.torques = np.zeros(len(JOINTS))
        self._advance()

    def settle_references(self) -> None:
        """Nothing to settle: a humanoid holds no CoM reference of its own."""

    def end_steps(self, robot: int) -> None:
        """Robot ``robot`` drops its footsteps (its agent is gone)."""
        rb = self._robot(robot)
        rb.footsteps = []
        rb.steps_ended = True

    def apply(self, fault: object) -> None:
        """Inject a fault: reset, a push on the pelvis, a sensor dropout.

        Raises:
            Rejected: not a valid fault, or one a humanoid world cannot apply (slip, payload).
        """
        faults_mod.check(fault, self.scenario.sim)
        if isinstance(fault, ResetCmd):
            self.reset()
        elif isinstance(fault, PushCmd):
            rb = self._robot(fault.robot)
            rb.push = np.array([fault.fx, fault.fy, 0.0])
            rb.push_ticks = max(1, round(fault.duration_s / self._T))
        elif isinstance(fault, DropoutCmd):
            self._robot(fault.robot).dropout_ticks = fault.ticks
        else:
            raise Rejected(f"the g1 world cannot apply {type(fault).__name__}")

    def readings(self, robot: int) -> G1Readings:
        """Every sensor of robot ``robot`` at the current tick (no noise but the encoders'
        quantization, ``sim.encoder_resolution``)."""
        rb = self._robot(robot)
        return rb.read(self.data, self.time, self.scenario.sim.encoder_resolution)

    def sensors(self, robot: int, seq: int = 0, sender: str = "simulator") -> Sensors | None:
        """The bus view of :meth:`readings` (None during a dropout).

        Raises:
            Rejected: ``robot`` is not 1 or 2.
        """
        rb = self._robot(robot)
        if rb.dropout_ticks > 0:
            return None
        sim = self.scenario.sim
        rng = np.random.default_rng([sim.seed, robot, self._tick])
        r = self.readings(robot)
        contacts = self.contacts(robot)
        b = rb.map.base_qpos
        pose = self.data.qpos[b : b + 7]
        odo = rng.normal(0.0, sim.odometry_noise, 2)
        cmd = rb.com_cmd
        return Sensors(
            header=self._header(seq, sender),
            robot=robot,
            joint_positions=dict(zip(JOINTS, r.q.tolist(), strict=True)),
            motor_position_errors=dict(zip(JOINTS, (rb.targets - r.q).tolist(), strict=True)),
            imu_acc=tuple((r.imu_acc + rng.normal(0.0, sim.imu_noise, 3)).tolist()),
            imu_gyro=tuple((r.imu_gyro + rng.normal(0.0, sim.gyro_noise, 3)).tolist()),
            odometry=(
                float(pose[0] + odo[0]),
                float(pose[1] + odo[1]),
                yaw_of(pose[3:7]),
            ),
            foot_forces={side: contacts.per_sole[g] for side, g in rb.soles.items()},
            com_reference=None if cmd is None else tuple(cmd.com),
            rest_delta_xc=None if cmd is None else cmd.rest_delta_xc,
            step_offset=None if cmd is None else cmd.step_offset,
            steps_ended=rb.steps_ended,
        )

    def contacts(self, robot: int) -> SoleContacts:
        """Robot ``robot``'s sole contacts with the floor at the current tick."""
        rb = self._robot(robot)
        return sole_contacts(self.model, self.data, list(rb.soles.values()))

    def fallen(self, robot: int) -> bool:
        """Whether robot ``robot``'s pelvis is below ``robot.fall_height`` or tilted beyond
        ``robot.fall_tilt``."""
        rb = self._robot(robot)
        cfg = self.scenario.robot
        b = rb.map.base_qpos
        pose = self.data.qpos[b : b + 7]
        return bool(pose[2] < cfg.fall_height or tilt_of(pose[3:7]) > cfg.fall_tilt)

    def truth(self, seq: int = 0, sender: str = "simulator") -> Truth:
        """Ground truth of the current tick (logs, plots, tests)."""
        return Truth(
            header=self._header(seq, sender),
            robots=[self._robot_truth(r) for r in pair.ROBOTS],
            table=(0.0, 0.0, 0.0),
            payload=0.0,
            carried_mass=0.0,
            collision=False,
            dropouts=[self._robots[r].dropout_ticks for r in pair.ROBOTS],
        )

    def launch_viewer(self) -> object:
        """Open MuJoCo's passive viewer on this world; call ``.sync()`` on it after each tick."""
        import mujoco.viewer  # only when asked: needs a display

        return mujoco.viewer.launch_passive(self.model, self.data)

    # -- internals ----------------------------------------------------------------------------

    def _robot(self, robot: int) -> HumanoidRobot:
        if robot not in self._robots:
            raise Rejected(f"robot must be 1 or 2, got {robot!r}")
        return self._robots[robot]

    def _robot_truth(self, robot: int) -> RobotTruth:
        rb = self._robots[robot]
        d = self.data
        contacts = self.contacts(robot)
        polygon = contacts.support_polygon()
        cop = contacts.cop()
        zmp = (
            cop
            if cop is not None
            else (float(d.subtree_com[rb.pelvis][0]), float(d.subtree_com[rb.pelvis][1]))
        )
        feet = []
        for side in ("left", "right"):
            g = rb.soles[side]
            x, y = d.geom_xpos[g][:2]
            R = d.geom_xmat[g].reshape(3, 3)
            feet.append((float(x), float(y), math.atan2(R[1, 0], R[0, 0])))
        b = rb.map.base_qpos
        return RobotTruth(
            com=tuple(d.subtree_com[rb.pelvis].tolist()),
            com_vel=tuple(d.subtree_linvel[rb.pelvis].tolist()),
            com_acc=tuple(rb.com_acc.tolist()),
            yaw=yaw_of(d.qpos[b + 3 : b + 7]),
            hands=[tuple(d.xpos[h].tolist()) for h in rb.hands],
            hand_force=(0.0, 0.0, 0.0),
            zmp=zmp,
            zmp_in_support=cop is not None and inside_polygon(cop, polygon),
            support_polygon=polygon,
            feet=feet,
            fallen=self.fallen(robot),
        )

    def _apply_controls(self) -> None:
        """Servo targets (feed-forward folded in as τ / k_p) and pushes into MuJoCo."""
        for rb in self._robots.values():
            self.data.ctrl[rb.map.actuators] = rb.targets + rb.torques / rb.kp
            push = rb.push if rb.push_ticks > 0 else np.zeros(3)
            self.data.xfrc_applied[rb.pelvis, :3] = push

    def _advance(self) -> None:
        """Apply the faults due now, run the tick's substeps, count the tick."""
        while self._pending and self._pending[0].at_s <= self.time + 1e-9:
            self.apply(faults_mod.from_config(self._pending.pop(0)))
        self._apply_controls()
        for _ in range(self.substeps):
            mujoco.mj_step(self.model, self.data)
        self._tick += 1
        for rb in self._robots.values():
            rb.push_ticks = max(0, rb.push_ticks - 1)
            rb.dropout_ticks = max(0, rb.dropout_ticks - 1)
        self._finish_tick()
        for rb in self._robots.values():
            v = self.data.subtree_linvel[rb.pelvis].copy()
            rb.com_acc = (v - rb.prev_com_vel) / self._T
            rb.prev_com_vel = v

    def _finish_tick(self) -> None:
        """Positions, velocities, sensors and contact forces of the tick's state."""
        self.data.time = self.time
        mujoco.mj_forward(self.model, self.data)
        mujoco.mj_rnePostConstraint(self.model, self.data)
        mujoco.mj_subtreeVel(self.model, self.data)

    def _header(self, seq: int, sender: str) -> Header:
        return Header(stamp=self.time, tick=self._tick, sender=sender, seq=seq)
