"""What the simulator and the robot agents must agree on about the robot (common/assets/robot.xml).

The MJCF file is the single source of the kinematics and inertias: MuJoCo loads it in the
simulator, Pinocchio (``pinocchio.buildModelFromMJCF(ROBOT_XML)``) in the robot agents. This
module only names things and derives the PD servo gains from the scenario, so both sides use
the same K of eq. 28 (τ_m = K (q_d − q)).

Frames: the ``torso`` frame is at the robot's CoM (z_c = 0.315 m above the floor in the
standalone file), x forward, y left, z up. Hands: bodies ``l_hand`` / ``r_hand`` (sites
``l_hand_site`` / ``r_hand_site``)
at the grip points; the nominal posture q = 0 is the carrying posture of the paper's Fig. 1.

Why the hands are compliant only along the carrying axis (documented choice):

- shoulder pitch, shoulder roll and elbow have Nao-like PD servos (``ArmConfig.servo_kp``);
  a horizontal hand force F_x loads the shoulder pitch through the vertical lever
  |z_hand − z_shoulder| = 0.165 m, which is the position error the compliance loop reads
  (eq. 28, Fig. 15); the vertical load (≤ 12 N per robot, ≤ 6 N per hand) loads shoulder
  pitch and elbow through the 0.10 m forearm and gives a few degrees of error;
- the hand hangs 6 cm below a low-gain wrist-pitch servo: rotating the wrist moves the grip
  point along x only, and a vertical force has no lever arm on it. Its gain is chosen so the
  series stiffness of the whole arm along the carrying axis is ``ArmConfig.hand_stiffness``
  (the paper's 50-100 N/m; both arms together);
- the hand link leans back by ``HAND_LEAN`` = 1.05 cm: with the default gains the cross
  compliance C_xz = Σ J_x J_z / kp vanishes (the shoulder and elbow terms are cancelled by the
  wrist's), so a vertical table load does not move the hands along the carrying axis and does
  not build an internal push/pull between the two robots.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from common.config import ArmConfig, ConfigError

ROBOT_XML = Path(__file__).resolve().parent / "assets" / "robot.xml"
"""The one robot MJCF.

Pinocchio (``buildModelFromMJCF``) makes the jointless root body ``torso`` its universe: hand
placements it computes are in the torso frame (MuJoCo's standalone load puts the torso Z_C
above the origin). Gravity torques and Jacobians agree to rounding (tests/test_robot_model.py).
"""

TORSO = "torso"
"""Torso body; its frame is at the CoM (z_c above the floor)."""

Z_C = 0.315
"""Height of the torso frame (robot CoM) above the floor in robot.xml, m."""

ARM_JOINTS: tuple[str, ...] = (
    "l_shoulder_pitch",
    "l_shoulder_roll",
    "l_elbow",
    "l_wrist_pitch",
    "r_shoulder_pitch",
    "r_shoulder_roll",
    "r_elbow",
    "r_wrist_pitch",
)
"""Every actuated arm joint, in the order of the MJCF (and of Pinocchio's q)."""

NAO_ARM_JOINTS: tuple[str, ...] = tuple(j for j in ARM_JOINTS if "wrist" not in j)
"""The arm joints the agents control (Nao's shoulder pitch/roll and elbow)."""

SHOULDER_PITCH: dict[str, str] = {"left": "l_shoulder_pitch", "right": "r_shoulder_pitch"}
"""The joint whose position error the compliance loop reads (Fig. 15)."""

HANDS: tuple[str, str] = ("l_hand", "r_hand")
"""Hand bodies at the grip points: left, right (Pinocchio frames of type BODY)."""

HAND_SITES: tuple[str, str] = ("l_hand_site", "r_hand_site")
"""MuJoCo sites at the same grip points (distinct names: Pinocchio frame names must be unique)."""

SHOULDER_FT_SITES: tuple[str, str] = ("l_shoulder_ft", "r_shoulder_ft")
"""Sites of the shoulder force/torque sensors (interaction torso ↔ arm)."""

IMU_SITE = "torso_imu"

NOMINAL_Q: dict[str, float] = dict.fromkeys(ARM_JOINTS, 0.0)
"""Carrying posture (Fig. 1), rad: upper arm down, forearm forward, hand hanging."""

NOMINAL_HAND: dict[str, tuple[float, float, float]] = {
    "l_hand": (0.10, 0.098, -0.065),
    "r_hand": (0.10, -0.098, -0.065),
}
"""Grip points in the torso frame at NOMINAL_Q, m (x = the paper's x_href = 0.1 m)."""

# Vertical lever arms of the pitch joints to the grip point at NOMINAL_Q, m (from robot.xml):
# a joint rotation δq about y moves the grip point by |lever| δq along x.
PITCH_LEVERS: dict[str, float] = {"shoulder_pitch": 0.165, "elbow": 0.06, "wrist_pitch": 0.06}

HAND_LEAN = 0.0105
"""Grip point behind the wrist axis along x at NOMINAL_Q, m."""

TOTAL_MASS = 5.1
"""Mass of the whole robot in robot.xml, kg (ModelConfig.M)."""


@dataclass(frozen=True)
class ServoGains:
    """PD position servo τ = kp (q_d − q) − kd q̇ of one joint (eq. 28 with K = kp)."""

    kp: float
    """N·m/rad."""
    kd: float
    """N·m·s/rad."""


def wrist_kp(arm: ArmConfig) -> float:
    """Wrist-pitch stiffness giving the hand stiffness ``arm.hand_stiffness`` along x, N·m/rad.

    Per arm, the compliances along the carrying axis add in series:
    c = Σ lever_j² / kp_j; both arms act in parallel, so c_arm = 2 / hand_stiffness.
    """
    c_arm = 2.0 / arm.hand_stiffness
    c_stiff = (PITCH_LEVERS["shoulder_pitch"] ** 2 + PITCH_LEVERS["elbow"] ** 2) / arm.servo_kp
    c_wrist = c_arm - c_stiff
    if c_wrist <= 0.0:
        raise ConfigError(
            f"hand_stiffness {arm.hand_stiffness} N/m is stiffer than the shoulder/elbow servos "
            f"allow (kp {arm.servo_kp} N·m/rad)"
        )
    return PITCH_LEVERS["wrist_pitch"] ** 2 / c_wrist


def servo_gains(arm: ArmConfig) -> dict[str, ServoGains]:
    """PD gains of every arm joint, by joint name (the simulator's servos; K of eq. 28)."""
    gains = {}
    kw = wrist_kp(arm)
    for joint in ARM_JOINTS:
        if "wrist" in joint:
            gains[joint] = ServoGains(kp=kw, kd=arm.wrist_kd)
        else:
            gains[joint] = ServoGains(kp=arm.servo_kp, kd=arm.servo_kd)
    return gains


def hand_stiffness_along_axis(gains: dict[str, ServoGains]) -> float:
    """Stiffness of both hands together along the carrying axis at NOMINAL_Q, N/m."""
    c = (
        PITCH_LEVERS["shoulder_pitch"] ** 2 / gains["l_shoulder_pitch"].kp
        + PITCH_LEVERS["elbow"] ** 2 / gains["l_elbow"].kp
        + PITCH_LEVERS["wrist_pitch"] ** 2 / gains["l_wrist_pitch"].kp
    )
    return 2.0 / c
