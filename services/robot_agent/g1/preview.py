"""Kajita's ZMP preview control (Kajita et al., ICRA 2003) on the cart-table model.

Per axis, state x = (c, ċ, c̈) (m, m/s, m/s²), input the jerk u, output the ZMP
p = c − (z_c / g) c̈; u_k = −K x_k + Σ_j f_j p_ref(k + j) over the horizon, the gains from
the discrete Riccati equation. Here it runs over the whole plan before the walk (the plan is
known): it gives the CoM reference the whole-body IK follows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from common.arrays import Array


@dataclass(frozen=True)
class PreviewGains:
    """The preview controller of one cart-table (period ``dt`` s)."""

    A: Array
    B: Array
    C: Array
    K: Array
    """State feedback, 1 × 3."""
    f: Array
    """Preview gains on p_ref(k + 1 … k + N)."""


def preview_gains(dt: float, z_c: float, g: float, horizon_s: float, R: float) -> PreviewGains:
    """The gains for CoM height ``z_c`` (m), gravity ``g`` (m/s²), a ``horizon_s`` preview
    and jerk weight ``R`` (ZMP error weight 1)."""
    A = np.array([[1.0, dt, dt * dt / 2.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    B = np.array([[dt**3 / 6.0], [dt * dt / 2.0], [dt]])
    C = np.array([[1.0, 0.0, -z_c / g]])
    P = scipy.linalg.solve_discrete_are(A, B, C.T @ C, R)
    s_inv = 1.0 / (R + (B.T @ P @ B)[0, 0])
    K = s_inv * (B.T @ P @ A)
    Ac = A - B @ K
    X = C.T.copy()
    f = []
    for _ in range(round(horizon_s / dt)):
        f.append(s_inv * (B.T @ X)[0, 0])
        X = Ac.T @ X
    return PreviewGains(A=A, B=B, C=C, K=K, f=np.array(f))


def com_trajectory(
    gains: PreviewGains, zmp_ref: Array, com0: Array, ticks: int
) -> tuple[Array, Array, Array]:
    """CoM position, velocity and planned ZMP (each ``ticks`` × 2, m, m/s, m) of the preview
    controller from rest at ``com0`` (x, y) over ``zmp_ref`` (at least ticks + N rows)."""
    n = len(gains.f)
    c = np.zeros((ticks, 2))
    v = np.zeros((ticks, 2))
    p = np.zeros((ticks, 2))
    for axis in range(2):
        x = np.array([com0[axis], 0.0, 0.0])
        for k in range(ticks):
            u = -(gains.K @ x)[0] + gains.f @ zmp_ref[k + 1 : k + 1 + n, axis]
            x = gains.A @ x + gains.B[:, 0] * u
            c[k, axis], v[k, axis] = x[0], x[1]
            p[k, axis] = (gains.C @ x)[0]
    return c, v, p
