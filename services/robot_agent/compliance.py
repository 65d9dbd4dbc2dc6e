"""Arm compliance controller (section 8.2.1, Fig. 15).

Along the carrying axis (torso x), the hands' target is offset from the reference by

    Δx^h = Kp2 · ℓ · Kp1 · dz(q_e − q_e⁰ − q_e^ref)  +  K_ff · dz(F̂_x)

- feedback (main loop): q_e is the shoulder-pitch motor position error (mean of both arms,
  rad, eq. 28). q_e⁰ is the error the model predicts without a horizontal hand force
  (gravity g(q), eq. 26, plus the estimated vertical table load through Jᵀ, eq. 27), so the
  loop reacts to F_x and not to the payload; the paper's hand-tuned q_e^ref is the config
  offset on top. Kp1 turns the error into a shoulder displacement (rad); ℓ (m/rad, the
  shoulder-pitch lever to the grip point, from the Jacobian) and Kp2 turn it into a hand
  displacement;
- feedforward: the observer's total external force F̂_x (N) through K_ff (m/N);
- dz(·) are the deadbands of both signals (``q_e_threshold``, ``force_threshold``): inside
  them the value is taken as 0.

The offset is clipped to ±``hand_range``, low-passed (``time_constant``) and turned into
joint targets by the arm IK (:mod:`services.robot_agent.arm_ik`), which puts each grip point
at reference + offset with the hand link kept at its reference pitch: the hands move in a
plane parallel to the floor, as in the paper. The steady-state compliance is therefore
c = K_ff + Kp2·Kp1·ℓ²/(2 K_sp) (m/N, K_sp the shoulder-pitch servo gain, each arm
carrying half of F_x): see
:meth:`ArmCompliance.static_compliance`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from common.arrays import Array
from common.config import ArmConfig
from common.filters import low_pass, low_pass_gain
from services.robot_agent.arm_ik import ArmIk
from services.robot_agent.kinematics import ArmModel


@dataclass
class ArmCompliance:
    """Fig. 15 controller for one robot; :meth:`update` every tick → arm joint targets."""

    arm: ArmModel
    cfg: ArmConfig
    kp: Array
    """Servo gain K of eq. 28 per joint (q order), N·m/rad (common.robot_model.servo_gains)."""
    dt: float
    """Control period T, s."""
    q_ref: Array
    """Reference arm posture (the carrying posture), rad."""
    offset: float = 0.0
    """Current hand offset along the torso x axis, m (positive: hands forward)."""
    held: bool = False
    """Holding: targets frozen where they are (partner silent)."""
    hand_refs: tuple[pin.SE3, pin.SE3] = field(init=False)
    """Reference hand poses T_r^{h,ref} (left, right), torso frame."""
    q_target: Array = field(init=False)
    ik: ArmIk = field(init=False)
    """The damped least-squares IK that turns hand targets into joint targets."""
    _sp: tuple[int, int] = field(init=False)
    _ik_done: tuple[float, tuple[pin.SE3, pin.SE3], Array] | None = field(init=False, default=None)
    """(offset, hand_refs, q_target) of the last IK that converged: the same target from
    the same q_target needs no IK (the solve would return q_target unchanged)."""

    def __post_init__(self) -> None:
        self.hand_refs = tuple(p.copy() for p in self.arm.hand_poses(self.q_ref))  # type: ignore[assignment]
        self.q_target = np.array(self.q_ref, dtype=float)
        self.ik = ArmIk(self.arm)
        names = self.arm.joint_names
        self._sp = (names.index("l_shoulder_pitch"), names.index("r_shoulder_pitch"))

    # -- the two signals of Fig. 15 ------------------------------------------------------

    def shoulder_lever(self, q: Array) -> float:
        """ℓ: grip-point motion along x per unit *decrease* of shoulder pitch, m/rad (mean)."""
        jl, jr = self.arm.hand_jacobians(q)
        return float(-0.5 * (jl[0, self._sp[0]] + jr[0, self._sp[1]]))

    def shoulder_error_without_fx(self, q: Array, hand_forces: Array) -> float:
        """q_e⁰: shoulder-pitch error the model predicts with F_x = 0, rad (eqs. 26-28).

        τ_m = g(q) − Jᵀ F_ext (static arm), with the estimated hand forces minus their x part.
        """
        jl, jr = self.arm.hand_jacobians(q)  # memoized per q: shared with the agent's tick
        f = np.array(hand_forces, dtype=float).reshape(2, 3)
        f[:, 0] = 0.0
        tau = self.arm.gravity(q) - jl[:3].T @ f[0] - jr[:3].T @ f[1]
        i, j = self._sp
        return (float(tau[i] / self.kp[i]) + float(tau[j] / self.kp[j])) / 2.0

    def static_compliance(self, q: Array | None = None) -> float:
        """Steady-state hand yield per N of total F_x, m/N (inside the range, outside deadbands).

        Each shoulder sees the half of F_x its hand carries, hence the factor 2.
        """
        q = self.q_ref if q is None else q
        lever = self.shoulder_lever(q)
        k_sp = float(np.mean([self.kp[i] for i in self._sp]))
        return self.cfg.K_ff + self.cfg.Kp2 * self.cfg.Kp1 * lever**2 / (2.0 * k_sp)

    # -- tick ----------------------------------------------------------------------------

    def target_offset(
        self, q: Array, position_errors: Array, hand_forces: Array, force_x: float
    ) -> float:
        """Δx^h of Fig. 15 (m) before the clip and the lag."""
        i, j = self._sp
        q_e = (float(position_errors[i]) + float(position_errors[j])) / 2.0
        e = q_e - self.shoulder_error_without_fx(q, hand_forces) - self.cfg.q_e_ref
        e = _deadband(e, self.cfg.q_e_threshold)
        fx = _deadband(float(force_x), self.cfg.force_threshold)
        feedback = self.cfg.Kp2 * self.shoulder_lever(q) * self.cfg.Kp1 * e
        return feedback + self.cfg.K_ff * fx

    def update(self, q: Array, position_errors: Array, hand_forces: Array, force_x: float) -> Array:
        """Arm joint targets (rad, q order) for this tick.

        ``q``: measured joints, rad; ``position_errors``: q_d − q per joint, rad;
        ``hand_forces``: observer's left+right external forces (6), N; ``force_x``: the
        observer's total F_x after its deadband, N. All in the torso frame.
        """
        if self.held:
            return self.q_target
        if not self.cfg.enabled:
            target = 0.0
        else:
            target = self.target_offset(q, position_errors, hand_forces, force_x)
        r = self.cfg.hand_range
        target = min(max(float(target), -r), r)
        self.offset = low_pass(self.offset, target, low_pass_gain(self.dt, self.cfg.time_constant))
        done = self._ik_done
        if (
            done is not None
            and done[0] == self.offset
            and done[1] is self.hand_refs
            and done[2] is self.q_target
        ):
            return self.q_target  # same target, already converged: the IK is a no-op
        self.q_target, converged = self.ik.solve(
            self.q_target,
            self.hand_targets(),
            self.cfg.ik_iterations,
            tolerance=self.cfg.ik_tolerance,
        )
        self._ik_done = (self.offset, self.hand_refs, self.q_target) if converged else None
        return self.q_target

    def hand_targets(self) -> tuple[pin.SE3, pin.SE3]:
        """Reference hand poses shifted by the current offset along the torso x axis."""
        shift = np.array([self.offset, 0.0, 0.0])
        return tuple(pin.SE3(r.rotation, r.translation + shift) for r in self.hand_refs)  # type: ignore[return-value]

    def joint_targets(self) -> dict[str, float]:
        return self.arm.dict_from_q(self.q_target)

    def hold(self) -> None:
        self.held = True

    def release(self) -> None:
        self.held = False


def _deadband(value: float, threshold: float) -> float:
    """Scalar :func:`services.robot_agent.force.deadband`: |v| < threshold reads as 0."""
    return 0.0 if abs(value) < threshold else value


def q_reference(arm: ArmModel, posture: Mapping[str, float]) -> Array:
    """Reference posture vector from a joint dict (e.g. common.robot_model.NOMINAL_Q), rad."""
    return arm.q_from_dict(posture)
