"""One robot agent: sensors + partner state + nominal footsteps → state, footsteps, arm command.

Plain class, no bus: the service calls :meth:`RobotAgent.step` once per control tick with
its own ``Sensors`` (never the simulator's truth) and the partner's latest ``RobotState``
(or None). Per tick (docs/architecture.md, "One lockstep tick", step 2):

1. hand poses by forward kinematics (eqs. 21-24) and the table pose in the torso frame;
2. external hand force from the servo errors (eqs. 26-28) → Kalman filter; mass share (29);
3. relative pose through the table (eq. 22) with the partner's published table pose →
   RP_err → synchronization FSM (Fig. 7);
4. footstep schedule with the FSM's modification (section 7);
5. arm compliance (Fig. 15) → joint targets.

Partner silent (no state, no table pose, or older than ``fsm.partner_timeout_ticks``):
stop walking with both feet down (at once in double support), hold the arms, say why;
resume when it is back.

Partner on another plan (its state's ``plan_stamp`` differs from this agent's: it restarted
with none, or missed a plan; while walking only after ``fsm.partner_timeout_ticks`` ticks):
stop walking with both feet down, arms compliant, until both walk the same plan again (the
next goal).

Cut off from its own robot long enough for the robot to stop stepping (its sensors say
``steps_ended``: the robot's watchdog finished the step it was in and took no other, as
when this agent's computer lost the robot's bus or its router restarted): the steps this
agent published were not walked, and the partner held on its own tick of the plan, so the
two plan clocks no longer agree. The agent forgets its plan, as a restarted agent knows
none: the partner holds for a partner without a plan, and the planner plans the last goal
again from where the pair stands, which both walk from the same tick
(services/planner/service.py).

Central MPC gone (:meth:`RobotAgent.central_mpc_gone`, from its liveliness): nothing moves
the CoMs any more while the feet would go on stepping, so the pair stops as on a user stop,
both robots on the same tick (``RobotState.stop_requested``), and walks on when it is back.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from common.arrays import Array
from common.config import Scenario
from common.filters import low_pass, low_pass_gain
from common.geometry import relative_pose, wrap_angle
from common.messages import (
    ArmCmd,
    Footstep,
    Footsteps,
    RobotState,
    Sensors,
    clip_text,
    header,
)
from common.robot_model import NOMINAL_Q, servo_gains
from common.world_map import WorldMap
from services.robot_agent.compliance import ArmCompliance, q_reference
from services.robot_agent.force import ForceObserver, hand_force_least_squares, motor_torques
from services.robot_agent.fsm import SyncFsm
from services.robot_agent.kinematics import (
    ArmModel,
    GripGeometry,
    hand_errors,
    hands_midpoint,
    object_pose,
    rotation_angle,
    rp_error,
)
from services.robot_agent.mass import MassEstimator
from services.robot_agent.schedule import FootCollision, FootstepSchedule

MAX_STD = 1e3
"""Reported in place of an infinite std (the bus rejects non-finite numbers), kg."""


@dataclass
class AgentOutput:
    """What the service publishes for one tick."""

    state: RobotState
    footsteps: Footsteps
    arm_cmd: ArmCmd


def map_collision(world_map: WorldMap, foot_length: float, foot_width: float) -> FootCollision:
    """Adapter: the scenario map's oriented-rectangle query for one foot (common.world_map)."""

    def collides(x: float, y: float, yaw: float) -> bool:
        return world_map.foot_collides(x, y, yaw, foot_length, foot_width)

    return collides


class RobotAgent:
    """The numerical core of ``robot_agent --robot i``."""

    def __init__(
        self,
        robot: int,
        scenario: Scenario,
        arm: ArmModel | None = None,
        collides: FootCollision | None = None,
    ) -> None:
        """``collides`` checks a foot footprint (default: the scenario's map, common.world_map)."""
        self.robot = robot
        self.scenario = scenario
        self.sender = f"robot_agent.{robot}"
        self.dt = scenario.model.T
        self.arm = arm or ArmModel.from_mjcf()
        gains = servo_gains(scenario.arm)
        self.kp = np.array([gains[n].kp for n in self.arm.joint_names])
        self.q_ref = q_reference(self.arm, NOMINAL_Q)
        if collides is None:
            gait = scenario.gait
            collides = map_collision(
                WorldMap.from_scenario(scenario), gait.foot_length, gait.foot_width
            )
        self.grip = GripGeometry(table_length=scenario.world.table.length, robot=robot)
        self.observer = ForceObserver(scenario.estimator, self.dt)
        self.mass = MassEstimator(
            g=scenario.model.g, dt=self.dt, time_constant=scenario.estimator.mass_time_constant
        )
        self.fsm = SyncFsm(scenario.fsm)
        self.schedule = FootstepSchedule(
            robot,
            scenario.fsm,
            self.dt,
            collides=collides,
            gait=scenario.gait,
            settle_lead=scenario.mpc.horizon_s,
        )
        self.compliance = ArmCompliance(self.arm, scenario.arm, self.kp, self.dt, self.q_ref)
        self._hand_ref = hands_midpoint(*self.compliance.hand_refs)
        self._stop_wanted = ""
        """A user stop asked of this agent (its reason), set from the bus at any time."""
        self._mpc_gone = ""
        """Why the pair must stop because the central MPC is gone ("" while it runs)."""
        self._stop_sent = ""
        """``stop_requested`` of the last state published (tick k − 1)."""
        self._rp = (0.0, 0.0)
        self._relative = (0.0, 0.0, 0.0)
        self._last_odom: tuple[float, Array] | None = None
        self._com_vel = np.zeros(2)
        self.pending_plan: tuple[list[Footstep], float] | None = None
        """A received plan and its stamp, s, until it takes effect (:meth:`receive_plan`)."""
        self.plan_stamp: float | None = None
        """Stamp of the plan in effect (the planner's message), s; None before the first."""
        self._plan_sent: float | None = None
        """``plan_stamp`` of the last state published (tick k − 1)."""
        self._plan_mismatch_ticks = 0

    # -- commands ------------------------------------------------------------------------

    def set_footsteps(self, steps: Sequence[Footstep], stamp: float) -> None:
        """Nominal footsteps of this robot (times from path start), planner stamp (s): from
        now on. A plan received from the planner goes through :meth:`receive_plan`."""
        self.schedule.load(steps, stamp)
        self.fsm.reset()
        self.plan_stamp = stamp

    def receive_plan(self, steps: Sequence[Footstep], stamp: float) -> None:
        """A plan from the planner, stamped ``stamp`` (s): it takes effect on the first tick
        at or after ``stamp + fsm.plan_apply_delay`` (at once if that has passed), so both
        agents, and so the MPC, switch to it on the same tick whatever the delivery delay."""
        self.pending_plan = (list(steps), stamp)

    def stop(self, reason: str = "stop command") -> None:
        """Ask for a user stop; the pair holds from the next tick (see :meth:`step`)."""
        self._stop_wanted = reason

    def resume(self) -> None:
        self._stop_wanted = ""

    @property
    def stop_wanted(self) -> str:
        """The reason of the user stop asked of this agent, "" when none is."""
        return self._stop_wanted

    def central_mpc_gone(self, reason: str = "central MPC gone") -> None:
        """The central MPC stopped (its liveliness token vanished): stop the pair like a user
        stop, from the next tick, until :meth:`central_mpc_back`. The simulator keeps the
        CoMs at their last reference meanwhile, so walking on would step away from them."""
        self._mpc_gone = reason

    def central_mpc_back(self) -> None:
        self._mpc_gone = ""

    @property
    def mpc_gone(self) -> str:
        """Why the pair is stopped for a central MPC that is gone, "" while it runs."""
        return self._mpc_gone

    def update_config(self, scenario: Scenario) -> None:
        """Run-time parameters (common.config.RUNTIME_PARAMS['robot_agent'])."""
        self.scenario = scenario
        self.compliance.cfg = scenario.arm
        self.fsm.cfg = scenario.fsm
        self.schedule.cfg = scenario.fsm

    # -- tick ----------------------------------------------------------------------------

    def _partner_silent(self, sensors: Sensors, partner: RobotState | None) -> str:
        if partner is None:
            return "partner silent"
        if partner.object_pose is None:
            return "partner has no table pose"
        if sensors.header.tick - partner.header.tick > self.scenario.fsm.partner_timeout_ticks:
            return f"partner silent since tick {partner.header.tick}"
        return ""

    def _other_plan(self, partner: RobotState) -> str:
        """Why the partner walks another plan than this agent, "" if it does not.

        Both switch plans on the same tick, and the partner's state of k − 1 is compared with
        this agent's of k − 1, so in lockstep they never differ in a normal run. While walking
        a difference counts only after ``fsm.partner_timeout_ticks`` (a real-time state may
        lag a tick or two); while holding it counts at once, or a partner back from a restart,
        without the plan, would release the hold for those ticks.
        """
        if partner.plan_stamp == self._plan_sent:
            self._plan_mismatch_ticks = 0
            return ""
        self._plan_mismatch_ticks += 1
        grace = self.scenario.fsm.partner_timeout_ticks
        if self._plan_mismatch_ticks <= grace and not self.schedule.holding:
            return ""
        return "partner has no plan" if partner.plan_stamp is None else "partner on another plan"

    def step(self, sensors: Sensors, partner: RobotState | None) -> AgentOutput:
        """One control tick (see the module docstring)."""
        t, tick = sensors.header.stamp, sensors.header.tick
        cut_off = self._cut_off(sensors)
        self._apply_due_plan(t)
        q = self.arm.q_from_dict(sensors.joint_positions, default=self.q_ref)
        q_err = self.arm.q_from_dict(sensors.motor_position_errors)

        # 1. kinematics, eqs. 21, 23, 24.
        T_hl, T_hr = self.arm.hand_poses(q)
        table = object_pose(T_hl, T_hr, self.grip)
        R_e, P_e = hand_errors(hands_midpoint(T_hl, T_hr), self._hand_ref)

        # 2. force (eqs. 26-28 + Kalman) and mass share (eq. 29).
        J_l, J_r = self.arm.hand_jacobians(q)
        forces = hand_force_least_squares(
            motor_torques(q_err, self.kp),
            self.arm.gravity(q),
            J_l,
            J_r,
            self.scenario.estimator.force_regularization,
        )
        self.observer.update(forces)
        hand_force = self.observer.output()
        self.mass.update(float(self.observer.total[2]), float(self.observer.total_variance[2]))

        # 3. relative pose (eq. 22) and the FSM.
        silent = self._partner_silent(sensors, partner)
        if not silent:
            assert partner is not None and partner.object_pose is not None
            other = tuple(partner.object_pose)
            self._relative = relative_pose(table, other)  # type: ignore[arg-type]
            # RP_err against the separation the central MPC plans (L + Δx_c*, which its
            # commands carry: the pair leans back against the load moment on purpose), not
            # against L. Before the MPC's first command nobody plans a separation: the FSM
            # waits for it.
            if sensors.rest_delta_xc is not None:
                self._rp = rp_error(
                    self.robot,
                    table,
                    other,  # type: ignore[arg-type]
                    self.scenario.model.L + sensors.rest_delta_xc,
                )
                self.fsm.update(self._rp[0])

        # 4. footsteps. A stop (the user's, or the MPC gone) holds from the tick after either
        # robot's state of k − 1 asked for it (this one's or the partner's): a command, or the
        # news of the MPC's end, reaches the two agents at different ticks, and holding one
        # tick apart could put one robot in double support and the other already in its next
        # swing — a step out of phase for good.
        wanted = self._stop_wanted or self._mpc_gone
        user_stop = self._stop_sent or (partner.stop_requested if partner is not None else "")
        other_plan = self._other_plan(partner) if partner is not None and not silent else ""
        reason = cut_off or user_stop or silent or other_plan
        if reason:
            self.schedule.hold(reason)
        elif self.schedule.holding:
            self.schedule.resume()
        self.schedule.advance(t, self.fsm.state, self._rp[0], sensors.step_offset)

        # 5. arms.
        if silent:
            self.compliance.hold()
        else:
            self.compliance.release()
        self.compliance.update(q, q_err, self.observer.x, float(hand_force[0]))

        com, vel = self._odometry(t, sensors.odometry)
        hdr = header(t, tick, self.sender, 0)
        state = RobotState(
            header=hdr,
            robot=self.robot,
            com=com,
            com_vel=vel,
            com_reference=sensors.com_reference,
            rp_error=[self._rp[0], self._rp[1]],
            relative_pose=list(self._relative),
            hand_position_error=[float(v) for v in P_e],
            hand_orientation_error=rotation_angle(R_e),
            hand_force=[float(v) for v in hand_force],
            mass_share=self.mass.share,
            mass_share_std=min(self.mass.std, MAX_STD),
            fsm_state=self.fsm.state,
            walking=self.schedule.walking,
            reason=clip_text(reason),  # however long the inputs it names, receivers take it
            stop_requested=clip_text(wanted),
            object_pose=list(table),
            plan_stamp=self.plan_stamp,
        )
        steps = Footsteps(
            header=hdr,
            robot=self.robot,
            steps=self.schedule.footsteps(),
            fsm_state=self.fsm.state,
            modified=self.schedule.modified,
        )
        arm_cmd = ArmCmd(
            header=hdr, robot=self.robot, joint_targets=self.compliance.joint_targets()
        )
        self._stop_sent = wanted
        self._plan_sent = self.plan_stamp
        return AgentOutput(state=state, footsteps=steps, arm_cmd=arm_cmd)

    def _cut_off(self, sensors: Sensors) -> str:
        """Why this agent forgets its plan on these sensors, "" if it keeps it: the robot
        stopped stepping (``Sensors.steps_ended``) while a plan was under way (see the
        module docstring)."""
        if not sensors.steps_ended or self.plan_stamp is None or self.schedule.done:
            return ""
        self.schedule.clear()
        self.fsm.reset()
        self.plan_stamp = None
        return "the robot stopped stepping without this agent: plan forgotten"

    def _apply_due_plan(self, t: float) -> None:
        if self.pending_plan is None:
            return
        steps, stamp = self.pending_plan
        if t + 1e-9 >= stamp + self.scenario.fsm.plan_apply_delay:
            self.set_footsteps(steps, stamp)
            self.pending_plan = None

    def _odometry(self, t: float, odom: Sequence[float]) -> tuple[list[float], list[float]]:
        """CoM estimate = torso odometry (x, y, yaw); velocity by a low-passed difference."""
        xy = np.array(odom[:2], dtype=float)
        if self._last_odom is not None and t > self._last_odom[0]:
            raw = (xy - self._last_odom[1]) / (t - self._last_odom[0])
            # Low-passed: the odometry noise would dominate a raw difference.
            a = low_pass_gain(self.dt, self.scenario.estimator.velocity_time_constant)
            self._com_vel = low_pass(self._com_vel, raw, a)
        self._last_odom = (t, xy)
        yaw = wrap_angle(odom[2])
        return [float(xy[0]), float(xy[1]), yaw], [float(v) for v in self._com_vel]
