"""External hand force from the arm servos (eqs. 25-28) fused in a Kalman filter.

Static arms (q̇ = q̈ = 0, eq. 26): the servo torque τ_m = K (q_d − q) (eq. 28) balances
gravity g(q) and the table. Eq. 27 reads τ_m − g(q) = Jᵀ F with F the force the hands
exert on the table; here we estimate the *external* force the table exerts on the hands,
F_ext = −F, which is what ``RobotState.hand_force`` carries (and the simulator's truth).

Frames: torso frame (x forward, y left, z up), N. Each hand has its own 3-D force; the
least squares (eq. 27) is over both arms stacked (8 joint torques, 6 unknowns), damped so a
near-singular arm cannot blow the estimate up. The Kalman filter (the paper's observer [13]
is Kalman based) smooths the per-hand forces with a random-walk model. The deadband of
section 8.2.1 zeroes small components of the output (not the filter state).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from common.arrays import Array
from common.config import EstimatorConfig


def motor_torques(position_errors: Array, kp: Array) -> Array:
    """τ_m = K (q_d − q) (eq. 28), N·m, per joint (K = the servo's kp, N·m/rad)."""
    return kp * position_errors


def hand_force_least_squares(
    tau_m: Array, gravity: Array, J_left: Array, J_right: Array, damping: float
) -> Array:
    """External forces on both hands (6: left xyz, right xyz), N, from eq. 27.

    Solves g(q) − τ_m = J_lᵀ F_l + J_rᵀ F_r in the damped least-squares sense:
    F = (AᵀA + λ I)⁻¹ Aᵀ (g − τ_m), with A = [J_lᵀ J_rᵀ] (nq × 6, linear rows of the
    6×nq hand Jacobians) and λ = ``damping``.
    """
    A = np.hstack([J_left[:3].T, J_right[:3].T])
    b = gravity - tau_m
    return np.linalg.solve(A.T @ A + damping * np.eye(6), A.T @ b)


def deadband(value: Array, threshold: float) -> Array:
    """Components with |v| < threshold read as 0, the others unchanged (section 8.2.1)."""
    v = np.asarray(value, dtype=float)
    return np.where(np.abs(v) < threshold, 0.0, v)


@dataclass
class ForceObserver:
    """Kalman filter on the two hand forces (state: 6, N; random walk; measurement: eq. 27).

    With H = I the filter is six scalar filters sharing Q = q·T and R = r (EstimatorConfig).
    """

    cfg: EstimatorConfig
    dt: float
    """Control period T, s."""
    x: Array = field(default_factory=lambda: np.zeros(6))
    """Left and right external hand force, N, torso frame."""
    P: Array = field(init=False)
    """Per-component variance, N² (the covariance is diagonal with H = I)."""

    def __post_init__(self) -> None:
        self.P = np.full(6, self.cfg.force_initial_std**2)

    def update(self, measured: Array) -> Array:
        """One predict + correct step with a measured 6-vector (N); returns the new state."""
        P_pred = self.P + self.cfg.force_process_noise * self.dt
        gain = P_pred / (P_pred + self.cfg.force_measurement_noise)
        self.x = self.x + gain * (np.asarray(measured, dtype=float) - self.x)
        self.P = (1.0 - gain) * P_pred
        return self.x

    @property
    def total(self) -> Array:
        """Sum of both hand forces (3), N, torso frame."""
        return self.x[:3] + self.x[3:]

    @property
    def total_variance(self) -> Array:
        """Variance of each component of :attr:`total`, N² (independent hands)."""
        return self.P[:3] + self.P[3:]

    def output(self) -> Array:
        """The total external force with the deadband applied, N (what the agent publishes)."""
        return deadband(self.total, self.cfg.force_deadband)
