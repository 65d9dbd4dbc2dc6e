"""Condensed (states eliminated) form of the horizon problem of eq. 17/19, unconstrained.

Without constraints the QP has the closed-form solution of the preview controller
(section 6.2.2: "when no constraints are added, the QP can be solved analytically"):

    U* = K_x X(k) + K_r (p_ref − offset) + k_L

with U = [u(k), …, u(k+N−1)] the stacked jerks (m/s³). The gains are computed once per
model (prefactored), so a solve is two matrix-vector products. This is the floor of the
benchmark, the reference the QP is checked against, and the LQ preview gain of the
stability analysis (Fig. 5).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from common.arrays import Array
from common.config import MpcConfig
from common.model import DELTA_ROW, AxisModel


def prediction_matrices(model: AxisModel, N: int) -> tuple[Array, Array]:
    """S_x (6N×6), S_u (6N×2N) with [X(k+1); …; X(k+N)] = S_x X(k) + S_u U."""
    A, B = model.A, model.B
    Sx = np.zeros((6 * N, 6))
    Su = np.zeros((6 * N, 2 * N))
    Ak = np.eye(6)
    powers = []  # A^j B for j = 0..N-1
    AjB = B.copy()
    for _ in range(N):
        powers.append(AjB)
        AjB = A @ AjB
    for j in range(N):
        Ak = A @ Ak
        Sx[6 * j : 6 * j + 6] = Ak
        for i in range(j + 1):
            Su[6 * j : 6 * j + 6, 2 * i : 2 * i + 2] = powers[j - i]
    return Sx, Su


def stage_cost(model: AxisModel, cfg: MpcConfig) -> Array:
    """Q_s (6×6): the state weight of one stage, C^T Q_e C + Q_x I + Q_d s s^T (eqs. 15, 19)."""
    return (
        cfg.Q_e * model.C.T @ model.C
        + cfg.Q_x * np.eye(6)
        + cfg.Q_d * np.outer(DELTA_ROW, DELTA_ROW)
    )


@dataclass(frozen=True)
class PreviewGains:
    """Unconstrained receding-horizon solution of eq. 19 for one model and horizon N."""

    K_x: Array
    """2N×6: jerks from the current state."""
    K_r: Array
    """2N×2N: jerks from the stacked ZMP reference minus offset, [p_1(k+1), p_2(k+1), …]."""
    k_L: Array
    """(2N,) constant part from the Q_d L term (Δx_c = s·X − L)."""
    H: Array
    """2N×2N Hessian of the condensed problem (½ U^T H U + g^T U)."""
    H_inv: Array
    """H⁻¹ (once per model): :mod:`condensed_qp` maps its multipliers to states with it."""
    S_x: Array
    """6N×6 state prediction from X(k)."""
    S_u: Array
    """6N×2N state prediction from U."""

    def rollout(self, x0: npt.ArrayLike, u: npt.ArrayLike) -> Array:
        """States X(k+1)…X(k+N), N×6, for jerks u (N×2)."""
        return (
            self.S_x @ np.asarray(x0, dtype=float)
            + self.S_u @ np.asarray(u, dtype=float).reshape(-1)
        ).reshape(-1, 6)

    def solve(self, x0: npt.ArrayLike, zmp_ref: npt.ArrayLike, offset: npt.ArrayLike) -> Array:
        """Optimal jerks U* (N×2), m/s³, for state x0 (6,) and reference (N×2), m."""
        r = (np.asarray(zmp_ref, dtype=float) - np.asarray(offset)).reshape(-1)
        return (self.K_x @ np.asarray(x0, dtype=float) + self.K_r @ r + self.k_L).reshape(-1, 2)


def preview_gains(model: AxisModel, cfg: MpcConfig, N: int) -> PreviewGains:
    """Prefactor the condensed unconstrained problem (the LQ preview gains)."""
    Sx, Su = prediction_matrices(model, N)
    Qs = stage_cost(model, cfg)
    # (I_N ⊗ Q_s) S_u without forming the 6N×6N block diagonal
    QSu = np.einsum("ab,jbc->jac", Qs, Su.reshape(N, 6, 2 * N)).reshape(6 * N, 2 * N)
    H = 2.0 * (Su.T @ QSu + cfg.R * np.eye(2 * N))
    # linear term g = 2 Su^T (Qbar Sx x0 + q), q_j = −Q_e C^T r_j − Q_d L s
    Hinv = np.linalg.inv(H)  # 144×144, once per model; symmetric positive definite (R > 0)
    K_x = -Hinv @ (2.0 * QSu.T @ Sx)
    # Su^T (I_N ⊗ C^T): block j of columns = Su_j^T C^T
    SuC = np.einsum("jbc,ib->cji", Su.reshape(N, 6, 2 * N), model.C).reshape(2 * N, 2 * N)
    K_r = Hinv @ (2.0 * cfg.Q_e * SuC)
    q_L = np.tile(cfg.Q_d * model.L * DELTA_ROW, N)
    k_L = Hinv @ (2.0 * Su.T @ q_L)
    return PreviewGains(K_x=K_x, K_r=K_r, k_L=k_L, H=H, H_inv=Hinv, S_x=Sx, S_u=Su)
