"""The G1's walking controller: plan, preview, IK, feed-forward, estimation, stabilizer.

Made at the first tick from the robot's own readings (IMU, encoders) and where it believes
it starts (x, y, m, world; heading 0: the plan's x is the start's +x). The whole walk is planned
then (``g1_walk`` section): footholds, ZMP reference and, by the ZMP preview, the CoM. Each
tick :meth:`WalkController.step` turns the readings into the 29 servo targets (rad) and
feed-forward torques (N·m) of ``common.g1.posture.joint_names`` order.

Re-anchoring (``g1_walk.reanchor``): when a swing foot has landed (its ankle F/T loaded past
the estimator's threshold, at the latest one double support after its planned landing), its
leg-kinematics anchor (services.robot_agent.g1.estimator) minus its planned foothold, e, moves
the rest of the walk: the remaining footholds and the standing foot's (walk_plan.WalkPlan
.shift), the ZMP reference and the preview's CoM (the preview is linear: its trajectory from
a state moved by e over a reference moved by e is the old one moved by e), and the IK's base
(the joints do not jump). The plan's frame then is where the feet really are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from common.arrays import Array
from common.config import Scenario
from common.g1.mujoco_model import SOLE_DEPTH
from common.g1.pinocchio_model import pinocchio_model
from common.g1.posture import joint_names, quat_wxyz_to_xyzw
from common.g1.readings import G1Readings
from services.robot_agent.g1.estimator import LOAD_THRESHOLD, BaseEstimate, LegImuEstimator
from services.robot_agent.g1.feedforward import Feedforward
from services.robot_agent.g1.preview import com_trajectory, preview_gains
from services.robot_agent.g1.stabilizer import DcmStabilizer
from services.robot_agent.g1.walk_plan import SIDES, WalkPlan
from services.robot_agent.g1.whole_body_ik import FOOT_FRAMES, WholeBodyIK


@dataclass(frozen=True)
class JointCommand:
    """One tick's servo command."""

    targets: Array
    """Joint position targets, rad."""
    torques: Array
    """Feed-forward torques, N·m."""


def start_configuration(model: pin.Model, r: G1Readings, x: float, y: float) -> Array:
    """Pinocchio's q of a robot standing with its pelvis above (x, y) (m, world): IMU
    orientation, encoder angles, the height that puts the lower ankle ``SOLE_DEPTH`` above
    the floor."""
    data = model.createData()
    q = pin.neutral(model)
    q[3:7] = quat_wxyz_to_xyzw(r.imu_quat)
    for name, angle in zip(joint_names(), r.q, strict=True):
        q[model.joints[model.getJointId(name)].idx_q] = angle
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    lowest = min(data.oMf[model.getFrameId(f)].translation[2] for f in FOOT_FRAMES.values())
    q[:3] = (x, y, SOLE_DEPTH - lowest)
    return q


class WalkController:
    """The walk of one G1 (see the module docstring).

    Args:
        scenario: ``g1_walk`` (the walk), ``model.T`` (the tick), ``model.g``.
        first: the readings of the first tick.
        start_xy: where the pelvis starts, m, world.
    """

    def __init__(
        self, scenario: Scenario, first: G1Readings, start_xy: tuple[float, float]
    ) -> None:
        cfg = scenario.g1_walk
        self.dt = scenario.model.T
        self.t0 = first.time
        self.model = pinocchio_model()
        q0 = start_configuration(self.model, first, *start_xy)
        data = self.model.createData()
        pin.forwardKinematics(self.model, data, q0)
        pin.updateFramePlacements(self.model, data)
        frames = {s: self.model.getFrameId(f) for s, f in FOOT_FRAMES.items()}
        self.feet0 = {s: data.oMf[frames[s]].translation.copy() for s in SIDES}
        com0 = pin.centerOfMass(self.model, data, q0).copy()
        self.z_c = float(com0[2])
        self.omega = math.sqrt(scenario.model.g / self.z_c)
        self.plan = WalkPlan(cfg, {s: self.feet0[s][:2] for s in SIDES})
        gains = preview_gains(
            self.dt, self.z_c, scenario.model.g, cfg.preview_horizon_s, cfg.preview_R
        )
        self.ticks = round(self.plan.end_time / self.dt)
        zmp = np.array(
            [self.plan.zmp_at(k * self.dt) for k in range(self.ticks + len(gains.f) + 1)]
        )
        self.com_ref, self.com_vel_ref, self.zmp_plan = com_trajectory(
            gains, zmp, com0[:2], self.ticks
        )
        self.ik = WholeBodyIK(self.model, q0)
        self.ik.converge(self._feet_targets(0.0), np.array([*self.com_ref[0], self.z_c]), self.dt)
        self.feedforward = Feedforward(self.model)
        self.estimator = LegImuEstimator(self.model, self.feet0, self.dt)
        self.stabilizer = DcmStabilizer(self.omega, cfg.dcm_gain, cfg.ankle_gain)
        self.acc_limit = cfg.acc_limit
        self._q_prev = self.ik.q.copy()
        self._v_prev = np.zeros(self.model.nv)
        self._joint_q = [self.model.joints[self.model.getJointId(n)].idx_q for n in joint_names()]
        self.reanchor = cfg.reanchor
        self._next_landing = 0
        self.anchor_offsets: list[Array] = []
        """Each re-anchoring's e, real − planned foothold, x, y, m."""
        self.estimate: BaseEstimate | None = None
        """The last tick's state estimate."""

    def done(self, time: float) -> bool:
        """Whether the walk is over at sim time ``time`` (s)."""
        return time - self.t0 >= self.plan.end_time

    def planned_zmp(self, time: float) -> Array:
        """The preview's ZMP at sim time ``time`` (s), x, y, m, world (re-anchored so far)."""
        k = min(max(0, round((time - self.t0) / self.dt)), self.ticks - 1)
        return self.zmp_plan[k].copy()

    def step(self, r: G1Readings) -> JointCommand:
        """The servo command for the tick of readings ``r``."""
        t = r.time - self.t0
        k = min(max(0, round(t / self.dt)), self.ticks - 1)
        self.estimate = est = self.estimator.update(r)
        if self.reanchor:
            self._reanchor(t, k, est)
        feet = self.plan.feet_at(t)
        q = self.ik.step(self._feet_targets(t), np.array([*self.com_ref[k], self.z_c]), self.dt)
        v = pin.difference(self.model, self._q_prev, q) / self.dt
        a = np.clip((v - self._v_prev) / self.dt, -self.acc_limit, self.acc_limit)
        self._q_prev, self._v_prev = q.copy(), v
        shares = self._shares(feet.stance, feet.xy, self.zmp_plan[k])
        foot_offset = self._foot_offset(est, feet.xy)
        shift = self.stabilizer.cop_shift(
            est.com, est.com_vel, self.com_ref[k], self.com_vel_ref[k], foot_offset
        )
        torques = self.feedforward.torques(
            q, v, a, shares, shift if self.stabilizer.ankle_gain else None
        )
        return JointCommand(targets=q[self._joint_q].copy(), torques=torques)

    def _reanchor(self, t: float, k: int, est: BaseEstimate) -> None:
        """Move the rest of the walk onto the foothold that has just landed (module docstring)."""
        swings = self.plan.swings
        if self._next_landing >= len(swings):
            return
        sw = swings[self._next_landing]
        landed = est.loads[sw.side] > LOAD_THRESHOLD and t >= sw.t_land
        if not landed and t < sw.t_land + self.plan.cfg.double_support_s:
            return
        e = self.estimator.anchors[sw.side][:2] - sw.end
        self.plan.shift(self._next_landing, e)
        self.com_ref[k:] += e
        self.zmp_plan[k:] += e
        self.ik.translate(e)
        self._q_prev[:2] += e
        self.anchor_offsets.append(e)
        self._next_landing += 1

    def _feet_targets(self, t: float) -> dict[str, pin.SE3]:
        feet = self.plan.feet_at(t)
        self.ik.set_heading(0.5 * (feet.yaw["left"] + feet.yaw["right"]))
        return {
            s: pin.SE3(
                pin.utils.rpyToMatrix(0.0, 0.0, feet.yaw[s]),
                np.array([*feet.xy[s], self.feet0[s][2] + feet.lift[s]]),
            )
            for s in SIDES
        }

    @staticmethod
    def _shares(stance: frozenset[str], xy: dict[str, Array], zmp: Array) -> dict[str, float]:
        """Each stance foot's share of the load: all on one foot, or by the lever rule on the
        planned ZMP between the two."""
        if len(stance) == 1:
            return {next(iter(stance)): 1.0}
        a, b = xy["left"], xy["right"]
        lam = float(np.clip(np.dot(zmp - a, b - a) / max(float(np.dot(b - a, b - a)), 1e-9), 0, 1))
        return {"left": 1.0 - lam, "right": lam}

    def _foot_offset(self, est: BaseEstimate, planned: dict[str, Array]) -> Array:
        """Load-weighted real − planned position of the loaded feet, x, y, m."""
        total = sum(est.loads.values())
        if total <= 1.0:
            return np.zeros(2)
        anchors = self.estimator.anchors
        return sum(est.loads[s] * (anchors[s][:2] - planned[s]) for s in SIDES) / total
