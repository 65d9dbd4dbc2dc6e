"""What the simulator keeps of each robot between ticks (references, fault effects, feet),
and where it starts.

Positions in m, angles in rad. A robot's own frame is the world frame shifted by the sum of
its slips (``slip_offset``): its CoM references and footsteps are in its own frame, its
feet (``feet``) and MuJoCo's qpos in the world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from common import pair
from common.arrays import Array
from common.config import Scenario, SimConfig
from common.messages import Footstep
from common.robot_model import ARM_JOINTS
from services.simulator.feet import FootPose, foot_pose

SIDES = ("left", "right")
"""The feet, in the order of every per-foot list (footsteps, mocap ids, truth)."""


@dataclass
class RobotState:
    """Mutable per-robot state of the simulator (targets, fault offsets, feet)."""

    com_ref: Array
    """CoM x, y to reach at the end of the tick, m (robot's own frame)."""
    com_vel: Array
    """CoM velocity at the end of the tick, m/s (robot's own frame)."""
    com_acc: Array
    """CoM acceleration at the end of the tick, m/s² (robot's own frame)."""
    yaw_ref: float
    """Torso yaw to hold, rad."""
    arm_targets: dict[str, float]
    """Arm servo targets q_d, rad, per joint."""
    steps: dict[str, list[Footstep]]
    """Footsteps each foot executes, sorted by t_start (robot's own frame)."""
    rest: dict[str, FootPose]
    """Where each foot stays when no footstep covers or precedes the time (own frame)."""
    slip_offset: Array = field(default_factory=lambda: np.zeros(2))
    """Sum of the slips: the robot's own frame is shifted by it in the world, m."""
    drift: Array = field(default_factory=lambda: np.zeros(2))
    """Odometry drift accumulated, m."""
    push: Array = field(default_factory=lambda: np.zeros(2))
    """Push force on the torso CoM, N, world (while ``push_ticks`` > 0)."""
    push_ticks: int = 0
    """Ticks the push still lasts."""
    dropout_ticks: int = 0
    """Ticks the sensors are still silent."""
    feet: dict[str, FootPose] = field(default_factory=dict)
    """Each foot at the current tick, m, rad, world."""
    held: bool = False
    """Holding still since hold() (cleared by the next CoM command)."""
    commanded: bool = False
    """A CoM command was taken since the reset: ``com_ref`` is reported in the sensors."""
    rest_delta_xc: float | None = None
    """``ComCmd.rest_delta_xc`` of the last CoM command taken, m (reported in the sensors)."""
    step_offset: list[float] | None = None
    """``ComCmd.step_offset`` of the last CoM command taken, m (reported in the sensors)."""
    steps_ended: bool = False
    """Since ``end_steps`` and until new footsteps: the robot takes none of its agent's
    steps (reported in the sensors)."""

    def come_to_rest(self, sim: SimConfig) -> None:
        """The base brakes on its own servo: its CoM reference moves to where its PD (ω =
        ``sim.com_bandwidth``, 1/s; ζ = ``sim.com_damping_ratio``) settles under the last
        command's velocity and acceleration feed-forward, ``com + a/ω² + 2ζ·v/ω`` (m), and
        those become zero.

        The servo's force is the same at that instant, so the acceleration stays continuous,
        and the CoM comes to rest on a reference it then reports (``Sensors.com_reference``).
        """
        w, zeta = sim.com_bandwidth, sim.com_damping_ratio
        self.com_ref = self.com_ref + self.com_acc / (w * w) + 2.0 * zeta * self.com_vel / w
        self.com_vel = np.zeros(2)
        self.com_acc = np.zeros(2)


def start_state(scenario: Scenario, robot: int, lean: float) -> RobotState:
    """Robot ``robot`` at rest at the scenario's start: its feet ``model.L`` from its
    partner's (``gait.foot_separation`` apart), its CoM reference ``lean`` (m) further back,
    nominal arms, no footsteps."""
    sc = scenario
    center = (sc.world.start.x, sc.world.start.y, sc.world.start.yaw)
    fx, fy, yaw = pair.robot_pose(center, sc.model.L, robot)
    x, y, _ = pair.robot_pose(center, sc.model.L + lean, robot)
    c, s = math.cos(yaw), math.sin(yaw)
    half = 0.5 * sc.gait.foot_separation
    rest = {
        "left": FootPose(fx - s * half, fy + c * half, 0.0, yaw, True),
        "right": FootPose(fx + s * half, fy - c * half, 0.0, yaw, True),
    }
    return RobotState(
        com_ref=np.array([x, y]),
        com_vel=np.zeros(2),
        com_acc=np.zeros(2),
        yaw_ref=yaw,
        arm_targets=dict.fromkeys(ARM_JOINTS, 0.0),
        steps={"left": [], "right": []},
        rest=rest,
        feet=dict(rest),
    )


def feet_in_own_frame(st: RobotState) -> dict[str, FootPose]:
    """Each foot where it is now, on the ground, in the robot's own frame (slip removed)."""
    dx, dy = st.slip_offset.tolist()
    return {side: FootPose(f.x - dx, f.y - dy, 0.0, f.yaw, True) for side, f in st.feet.items()}


def feet_at(st: RobotState, t: float) -> dict[str, FootPose]:
    """Each foot at sim time ``t`` (s), m, rad, world: its footsteps' pose shifted by the
    slips, with z = 0 (the measurements use the feet's plane pose and contact only)."""
    dx, dy = st.slip_offset.tolist()
    feet = {}
    for side in SIDES:
        f = foot_pose(st.steps[side], t, st.rest[side], 0.0)
        feet[side] = FootPose(f.x + dx, f.y + dy, f.z, f.yaw, f.contact)
    return feet
