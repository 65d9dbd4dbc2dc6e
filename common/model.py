"""The coupled robot-object-robot ZMP model of Hawley & Suleiman 2019, eqs. 4-14.

One *axis model* holds the discrete LTI system of eq. 11

    X(k+1) = A X(k) + B u(k),     p(k) = C X(k),     p_zmp(k) = p(k) + offset

for one horizontal axis of the carrying-axis frame (``common.pair.to_axis_frame``):
state X = [x_c1, ẋ_c1, ẍ_c1, x_c2, ẋ_c2, ẍ_c2] (m, m/s, m/s², eq. 12), input u = the two
CoM jerks (m/s³). ``p`` is the shifted output of eq. 10 and ``offset`` is what eq. 10
subtracts, so ``C X + offset`` is the physical ZMP of both robots (m, same axis).

Sagittal (carrying) axis: stiffnesses K1, K2, CoM distance L, hand references x1_href,
x2_href. Lateral axis: the same structure with K_lateral for both robots, L = 0 and the
hand reference y_href for both (section 5: "similar equations can be found for the ZMP on
the y axis").

Derivation note (the paper is inconsistent, see docs/paper-reproduction.md): substituting
eqs. 3-7 in eq. 2 gives, for robot 2, the ẍ_c2 coefficient
``-z_c2/(M̂2 g) · (M_c2 + (K_eq/K1) m0/2)`` — eq. 14's form. Eq. 9 prints ``K_eq m0/K1``
(the factor 1/2 of F_0 = -m0/2 ẍ_0 dropped). Eq. 14 also prints M_i where eqs. 8-9 (and
the derivation) have M̂_i = M_ci + m0/2 (eq. 4). This module uses the derived form: eq. 14's
coefficients with M̂_i.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from common.arrays import Array
from common.config import ModelConfig, Scenario

Axis = Literal["sagittal", "lateral"]

DELTA_ROW: Array = np.array([-1.0, 0.0, 0.0, 1.0, 0.0, 0.0])
"""Row s with Δx_c = s·X − L = x_c2 − x_c1 − L (eq. 19)."""


def k_eq(K1: float, K2: float) -> float:
    """Equivalent stiffness of the two compliant arms in series, N/m (after eq. 6)."""
    return K1 * K2 / (K1 + K2)


def m_hat(M: float, m0: float) -> float:
    """M̂_i = M_ci + m0/2, the robot mass plus its share of the load, kg (eq. 4)."""
    return M + 0.5 * m0


def state_matrices(T: float) -> tuple[Array, Array]:
    """A (6×6) and B (6×2) of eq. 13: two triple integrators, jerk input, period T in s."""
    a = np.array([[1.0, T, T * T / 2.0], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    b = np.array([[T**3 / 6.0], [T * T / 2.0], [T]])
    A = np.zeros((6, 6))
    B = np.zeros((6, 2))
    A[:3, :3] = a
    A[3:, 3:] = a
    B[:3, :1] = b
    B[3:, 1:] = b
    return A, B


def output_matrix(
    *,
    M: float,
    m0: float,
    K1: float,
    K2: float,
    z_c: float,
    g: float,
    printed_eq14: bool = False,
) -> Array:
    """C (2×6) of eq. 14 in its derived, consistent form (M̂_i, ``(K_eq/K1) m0/2``).

    Row i gives p_i of eq. 10 (ZMP of robot i minus its constant offset), m, from the state
    X of eq. 12. Both robots have mass M and CoM height z_c. ``printed_eq14=True`` gives
    eq. 14 as printed (M_i instead of M̂_i), only to compare with the paper's figures.
    """
    ke = k_eq(K1, K2)
    mh = M if printed_eq14 else m_hat(M, m0)
    a1 = ke / mh * (m0 / (2.0 * K1) + z_c / g)  # position coupling of robot 1 (eq. 8)
    a2 = ke / mh * (m0 / (2.0 * K2) + z_c / g)  # position coupling of robot 2 (eq. 9)
    r = ke / K1  # share of the relative motion the carried mass follows (x_0, after eq. 6)
    C = np.zeros((2, 6))
    C[0, 0] = 1.0 - a1
    C[0, 2] = -z_c / (mh * g) * (M + (1.0 - r) * m0 / 2.0)
    C[0, 3] = a1
    C[0, 5] = -m0 * z_c * r / (2.0 * mh * g)
    C[1, 0] = a2
    C[1, 2] = -(1.0 - r) * m0 * z_c / (2.0 * mh * g)
    C[1, 3] = 1.0 - a2
    C[1, 5] = -z_c / (mh * g) * (M + r * m0 / 2.0)
    return C


def zmp_offset(
    *,
    M: float,
    m0: float,
    K1: float,
    K2: float,
    z_c: float,
    g: float,
    L: float,
    x1_href: float,
    x2_href: float,
    printed_eq14: bool = False,
) -> Array:
    """The constant ZMP terms that eq. 10 removes: p_zmp = C X + offset, m (2,)."""
    ke = k_eq(K1, K2)
    mh = M if printed_eq14 else m_hat(M, m0)
    a1 = ke / mh * (m0 / (2.0 * K1) + z_c / g)
    a2 = ke / mh * (m0 / (2.0 * K2) + z_c / g)
    return np.array(
        [
            -a1 * L + m0 / (2.0 * mh) * x1_href,
            a2 * L + m0 / (2.0 * mh) * x2_href,
        ]
    )


@dataclass(frozen=True)
class AxisModel:
    """Discrete coupled model of one axis (eqs. 11-14) for one carried mass."""

    axis: Axis
    A: Array
    """6×6 state matrix (eq. 13)."""
    B: Array
    """6×2 input matrix (eq. 13), input = CoM jerks, m/s³."""
    C: Array
    """2×6 output matrix (eq. 14, derived form)."""
    offset: Array
    """(2,) constant ZMP terms of eq. 10, m."""
    L: float
    """Desired CoM distance along this axis, m (0 on the lateral axis)."""
    T: float
    """Sampling period, s."""
    m0: float
    """Carried mass, kg."""
    k_eq: float
    """Equivalent stiffness, N/m."""

    def zmp(self, X: npt.ArrayLike) -> Array:
        """Physical ZMP of both robots, m, for states X of shape (..., 6)."""
        return np.asarray(X) @ self.C.T + self.offset

    def delta_xc(self, X: npt.ArrayLike) -> Array:
        """Δx_c = x_c2 − x_c1 − L, m, for states X of shape (..., 6) (eq. 19)."""
        return np.asarray(X) @ DELTA_ROW - self.L

    def step(self, X: npt.ArrayLike, u: npt.ArrayLike) -> Array:
        """One tick of eq. 11."""
        return self.A @ np.asarray(X, dtype=float) + self.B @ np.asarray(u, dtype=float)


def axis_model(
    cfg: ModelConfig,
    axis: Axis = "sagittal",
    m0: float | None = None,
    *,
    printed_eq14: bool = False,
) -> AxisModel:
    """Build the model of ``axis`` from the config, with carried mass ``m0`` (default cfg.m0).

    ``printed_eq14`` selects eq. 14 exactly as printed (M_i for M̂_i): a comparison variant
    for docs/paper-reproduction.md, never the controller's model.
    """
    m0 = cfg.m0 if m0 is None else float(m0)
    if axis == "sagittal":
        K1, K2, L, h1, h2 = cfg.K1, cfg.K2, cfg.L, cfg.x1_href, cfg.x2_href
    elif axis == "lateral":
        K1 = K2 = cfg.K_lateral
        L, h1, h2 = 0.0, cfg.y_href, cfg.y_href
    else:
        raise ValueError(f"unknown axis {axis!r}")
    A, B = state_matrices(cfg.T)
    params = dict(M=cfg.M, m0=m0, K1=K1, K2=K2, z_c=cfg.z_c, g=cfg.g, printed_eq14=printed_eq14)
    return AxisModel(
        axis=axis,
        A=A,
        B=B,
        C=output_matrix(**params),
        offset=zmp_offset(**params, L=L, x1_href=h1, x2_href=h2),
        L=L,
        T=cfg.T,
        m0=m0,
        k_eq=k_eq(K1, K2),
    )


def rest_delta_xc(cfg: ModelConfig, m0: float, bounds: tuple[float, float] | None = None) -> float:
    """Δx_c of the sagittal model at rest with both ZMPs on their nominal feet, m.

    At rest (ẋ = ẍ = 0) with the feet L apart, p = C X + offset gives two linear equations in
    x_c1, x_c2: the load moment (m0/2 at x_href) is balanced by leaning back, which stretches
    the compliant arms, whose pull must be balanced too, so Δx_c* = 2c / (1 − a1 − a2) > 0.
    This separation is what the MPC plans for the carried mass, not a synchronization error
    (empty table: 1.6 cm, above the FSM's ε3 = 1 cm). ``bounds`` (eq. 20) clips it.
    """
    model = axis_model(cfg, "sagittal", m0)
    C2 = model.C[:, [0, 3]]
    x1, x2 = np.linalg.solve(C2, np.array([0.0, cfg.L]) - model.offset)
    delta = float(x2 - x1 - cfg.L)
    if bounds is not None:
        delta = min(max(delta, bounds[0]), bounds[1])
    return delta


def planned_rest_delta_xc(scenario: Scenario, m0: float) -> float:
    """The rest Δx_c the central MPC plans for a standing pair carrying m0 (kg), m:
    :func:`rest_delta_xc` clipped by eq. 20's bounds when the scenario's MPC uses them."""
    mpc = scenario.mpc
    bounds = (mpc.e_minus, mpc.e_plus) if mpc.use_delta_bounds else None
    return rest_delta_xc(scenario.model, m0, bounds)
