"""Arm kinematics with Pinocchio and the relative pose through the rigid table (eqs. 21-24).

Frames: everything here is in the robot's *torso frame* (x forward, y left, z up, origin at
the CoM, common/assets/robot.xml) unless stated. Planar poses are (x, y, yaw) in m, m, rad.

The MJCF torso has no base joint, so Pinocchio builds a fixed-base arm model whose root is
the torso: hand poses are computed relative to the torso frame, whatever the world placement.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from common.arrays import Array
from common.geometry import torso_offset_in_object_frame, wrap_angle

ROBOT_MJCF = Path(__file__).resolve().parents[2] / "common" / "assets" / "robot.xml"


ARM_SIDES = ("l", "r")
"""Left, right: the order of every per-hand pair here."""


@dataclass
class ArmModel:
    """Pinocchio model of both arms (fixed torso) with the indices the agent needs."""

    model: pin.Model
    data: pin.Data = field(init=False)
    joint_names: tuple[str, ...] = field(init=False)
    """Arm joints in configuration-vector order (one hinge each: nq = nv)."""
    torso_frame: int = field(init=False)
    hand_frames: tuple[int, int] = field(init=False)
    """Left, right hand bodies (grip points) frames."""
    arm_joints: tuple[tuple[int, ...], tuple[int, ...]] = field(init=False)
    """Indices in q of the left and right arm joints."""
    lower: Array = field(init=False)
    """Joint lower limits, rad (the model's, cached as an array)."""
    upper: Array = field(init=False)
    """Joint upper limits, rad."""
    _torso_inv: pin.SE3 | None = field(init=False, default=None)
    """Inverse torso placement when constant (torso on the fixed root), else None."""
    _memo_key: bytes | None = field(init=False, default=None)
    _memo: dict[str, object] = field(init=False, default_factory=dict)
    """Results at the last q asked for (poses, jacobians, gravity): several callers per tick
    ask for the same measured q; cleared whenever another q is asked for."""

    def __post_init__(self) -> None:
        self.data = self.model.createData()
        self.joint_names = tuple(self.model.names[1:])
        self.torso_frame = self.model.getFrameId("torso", pin.FrameType.BODY)
        self.hand_frames = (
            self.model.getFrameId("l_hand", pin.FrameType.BODY),
            self.model.getFrameId("r_hand", pin.FrameType.BODY),
        )
        self.arm_joints = tuple(  # type: ignore[assignment]
            tuple(i for i, n in enumerate(self.joint_names) if n.startswith(f"{s}_"))
            for s in ARM_SIDES
        )
        self.lower = np.array(self.model.lowerPositionLimit, dtype=float)
        self.upper = np.array(self.model.upperPositionLimit, dtype=float)
        if self.model.frames[self.torso_frame].parentJoint == 0:  # fixed to the root
            pin.forwardKinematics(self.model, self.data, pin.neutral(self.model))
            pin.updateFramePlacements(self.model, self.data)
            self._torso_inv = self.data.oMf[self.torso_frame].inverse()

    @classmethod
    def from_mjcf(cls, path: str | Path | None = None) -> ArmModel:
        """Load the robot MJCF (default: the project's one robot model)."""
        return cls(pin.buildModelFromMJCF(str(path or ROBOT_MJCF)))

    @property
    def nq(self) -> int:
        return self.model.nq

    def q_from_dict(self, joints: Mapping[str, float], default: Array | None = None) -> Array:
        """Joint dict (rad, by name) → configuration vector; missing joints from ``default``."""
        q = np.zeros(self.nq) if default is None else np.array(default, dtype=float)
        for i, name in enumerate(self.joint_names):
            if name in joints:
                q[i] = joints[name]
        return q

    def dict_from_q(self, q: Array) -> dict[str, float]:
        return {name: float(q[i]) for i, name in enumerate(self.joint_names)}

    def forward(self, q: Array) -> None:
        """Forward kinematics and frame placements for q (rad)."""
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)

    def _memo_get(self, q: Array, name: str) -> object | None:
        key = np.asarray(q, dtype=float).tobytes()
        if key != self._memo_key:
            self._memo_key = key
            self._memo.clear()
            return None
        return self._memo.get(name)

    def _poses_from_data(self) -> tuple[pin.SE3, pin.SE3]:
        """Hand poses in the torso frame from the frame placements now in ``data``."""
        oMf = self.data.oMf
        torso_inv = self._torso_inv
        if torso_inv is None:
            torso_inv = oMf[self.torso_frame].inverse()
        return torso_inv * oMf[self.hand_frames[0]], torso_inv * oMf[self.hand_frames[1]]

    def hand_poses(self, q: Array) -> tuple[pin.SE3, pin.SE3]:
        """T_{r}^{hl}, T_{r}^{hr}: left and right hand poses in the torso frame.

        Memoized for the last q (the returned poses are shared: do not modify them).
        """
        poses = self._memo_get(q, "poses")
        if poses is None:
            self.forward(q)
            poses = self._poses_from_data()
            self._memo["poses"] = poses
        return poses  # type: ignore[return-value]

    def hand_jacobians(self, q: Array) -> tuple[Array, Array]:
        """6×nq Jacobians of the hand sites (linear; angular), torso-aligned axes.

        The torso is the fixed root, so world-aligned = torso-aligned. Memoized for the last
        q (read-only arrays).
        """
        jacs = self._memo_get(q, "jacobians")
        if jacs is None:
            pin.computeJointJacobians(self.model, self.data, q)
            jacs = self._frame_jacobians()
            self._memo["jacobians"] = jacs
        return jacs  # type: ignore[return-value]

    def _frame_jacobians(self) -> tuple[Array, Array]:
        """Hand Jacobians from the joint Jacobians now in ``data`` (read-only arrays)."""
        rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        out = []
        for f in self.hand_frames:
            J = pin.getFrameJacobian(self.model, self.data, f, rf)
            J.flags.writeable = False
            out.append(J)
        return out[0], out[1]

    def poses_at(self, q: Array) -> tuple[pin.SE3, pin.SE3]:
        """Hand poses at q (rad), torso frame, not memoized (an IK iterate).

        Leaves the kinematics of q in ``data`` for :meth:`jacobians_at_last_poses`.
        """
        self.forward(q)
        return self._poses_from_data()

    def jacobians_at_last_poses(self) -> tuple[Array, Array]:
        """Hand Jacobians at the q of the last :meth:`poses_at` (no second FK pass)."""
        pin.computeJointJacobians(self.model, self.data)
        return self._frame_jacobians()

    def gravity(self, q: Array) -> Array:
        """g(q) of eq. 26: joint torques that hold the arms still against gravity, N·m.

        Memoized for the last q (read-only array).
        """
        g = self._memo_get(q, "gravity")
        if g is None:
            g = pin.computeGeneralizedGravity(self.model, self.data, q).copy()
            g.flags.writeable = False
            self._memo["gravity"] = g
        return g  # type: ignore[return-value]


# -- eq. 23-24: hands midpoint and errors to the reference ------------------------------------


def hands_midpoint(T_hl: pin.SE3, T_hr: pin.SE3) -> pin.SE3:
    """T_r^h = midpoint(T_r^hr, T_r^hl) (eq. 23): mean position, rotation halfway (geodesic)."""
    half = pin.exp3(0.5 * pin.log3(T_hl.rotation.T @ T_hr.rotation))
    return pin.SE3(T_hl.rotation @ half, 0.5 * (T_hl.translation + T_hr.translation))


def hand_errors(T_h: pin.SE3, T_h_ref: pin.SE3) -> tuple[Array, Array]:
    """(R_e, P_e) of eq. 24: R_e = R^{h,ref} R^{hᵀ}, P_e = P^{h,ref} − P^h (m), torso frame."""
    return T_h_ref.rotation @ T_h.rotation.T, T_h_ref.translation - T_h.translation


def rotation_angle(R: Array) -> float:
    """Angle of a rotation matrix, rad (the scalar orientation error |R_e|)."""
    return float(np.linalg.norm(pin.log3(R)))


# -- eq. 21-22: object pose and relative pose through the table ------------------------------


@dataclass(frozen=True)
class GripGeometry:
    """Where the hands hold the rigid table: the grip points of one robot are on the table
    end facing it, centred on the carrying axis, ``table_length / 2`` from the table centre.
    """

    table_length: float
    """Along the carrying axis, m (common.config.TableConfig.length)."""
    robot: int
    """1 or 2: robot 2 faces θ + π, so the object's x axis points backward in its torso."""


def object_pose(T_hl: pin.SE3, T_hr: pin.SE3, grip: GripGeometry) -> tuple[float, float, float]:
    """T_ob^{r_i} of eq. 21 as a planar pose (x, y, yaw) of the table centre in the torso frame.

    Each hand gives T_{r}^{h} T_{h}^{ob}; their midpoint is the table centre. The hand links
    can pivot in their grip (the compliant wrist), so the orientation of T_h^ob is taken
    from the grip line through both hands rather than from the hand links: the table end is
    the segment right→left hand, and its centre lies ``table_length / 2`` ahead of it,
    along the horizontal normal of that segment. For exact grips this is the same as eq. 21.
    """
    pl, pr = T_hl.translation[:2], T_hr.translation[:2]
    lateral = pl - pr
    lateral = lateral / np.linalg.norm(lateral)
    forward = np.array([lateral[1], -lateral[0]])  # lateral rotated by −90°: toward the table
    centre = 0.5 * (pl + pr) + 0.5 * grip.table_length * forward
    yaw = math.atan2(forward[1], forward[0])
    if grip.robot == 2:
        yaw = wrap_angle(yaw + math.pi)
    return float(centre[0]), float(centre[1]), yaw


def rp_error(
    robot: int,
    object_in_self: tuple[float, float, float],
    object_in_partner: tuple[float, float, float],
    L: float,
) -> tuple[float, float]:
    """RP_err = (distance along the carrying axis − L, lateral offset), m.

    Both torsos are placed in the object frame (x = carrying axis, robot 1 → robot 2), so
    both agents compute the same value from the same two poses (no frame-dependent sign).
    """
    pair = (
        (object_in_self, object_in_partner) if robot == 1 else (object_in_partner, object_in_self)
    )
    along, lateral = torso_offset_in_object_frame(*pair)
    return along - L, lateral
