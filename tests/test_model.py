"""The coupled model (common.model) against the paper's equations evaluated directly."""

import numpy as np
import pytest

from common.config import ModelConfig
from common.model import DELTA_ROW, axis_model, k_eq, m_hat, state_matrices


def zmp_from_eqs_2_to_7(cfg: ModelConfig, X: np.ndarray, m0: float) -> np.ndarray:
    """ZMP of both robots straight from eqs. 2-7 (no algebra), m."""
    g, M, z = cfg.g, cfg.M, cfg.z_c
    ke = k_eq(cfg.K1, cfg.K2)
    x1, _, a1, x2, _, a2 = X
    delta = x2 - x1 - cfg.L
    a0 = a1 + (a2 - a1) * ke / cfg.K1  # ẍ_0
    fn = -(M + m0 / 2.0) * g  # eq. 4
    F1 = -m0 / 2.0 * a0 + ke * delta  # eq. 6
    F2 = -m0 / 2.0 * a0 - ke * delta
    tau1 = m0 * g / 2.0 * (cfg.x1_href + delta * ke / cfg.K1)  # eq. 5
    tau2 = m0 * g / 2.0 * (cfg.x2_href - delta * ke / cfg.K2)  # eq. 7
    p1 = x1 + M * z / fn * a1 - z / fn * F1 - tau1 / fn  # eq. 2
    p2 = x2 + M * z / fn * a2 - z / fn * F2 - tau2 / fn
    return np.array([p1, p2])


@pytest.mark.parametrize("m0", [0.0, 1.0, 2.5])
@pytest.mark.parametrize("K", [(100.0, 100.0), (60.0, 150.0)])
def test_output_matrix_matches_eqs_2_to_7(m0, K):
    cfg = ModelConfig(K1=K[0], K2=K[1])
    model = axis_model(cfg, "sagittal", m0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        X = rng.normal(size=6) * [0.3, 0.1, 1.0, 0.3, 0.1, 1.0]
        # linear algebra vs direct evaluation: agreement to rounding (values are O(1) m)
        np.testing.assert_allclose(model.zmp(X), zmp_from_eqs_2_to_7(cfg, X, m0), atol=1e-12)


def test_printed_eq_9_coefficient_is_not_the_derived_one():
    """Eq. 9 prints M_c2 + K_eq m0/K1 for ẍ_c2; the derivation gives M_c2 + (K_eq/K1) m0/2."""
    cfg = ModelConfig()
    m0 = 1.0
    model = axis_model(cfg, "sagittal", m0)
    ke = k_eq(cfg.K1, cfg.K2)
    printed_eq9 = -cfg.z_c / (m_hat(cfg.M, m0) * cfg.g) * (cfg.M + ke * m0 / cfg.K1)
    derived = -cfg.z_c / (m_hat(cfg.M, m0) * cfg.g) * (cfg.M + ke / cfg.K1 * m0 / 2.0)
    assert model.C[1, 5] == pytest.approx(derived, rel=1e-12)
    assert abs(model.C[1, 5] - printed_eq9) > 1e-4  # the difference is real, not rounding


def test_symmetric_rest_pose_puts_zmp_under_com_shifted_by_load():
    """At Δx_c = 0 and rest, p_i = x_ci + m0/(2 M̂) x_i^href (the load moment, eq. 5)."""
    cfg = ModelConfig()
    model = axis_model(cfg, "sagittal", 1.0)
    X = np.array([0.0, 0, 0, cfg.L, 0, 0])
    mh = m_hat(cfg.M, 1.0)
    expected = [0.0 + 0.5 / mh * cfg.x1_href, cfg.L + 0.5 / mh * cfg.x2_href]
    np.testing.assert_allclose(model.zmp(X), expected, atol=1e-14)
    assert model.delta_xc(X) == pytest.approx(0.0)


def test_lateral_model_has_no_rest_offset_and_same_structure():
    cfg = ModelConfig()
    lat = axis_model(cfg, "lateral", 1.0)
    assert lat.L == 0.0
    np.testing.assert_allclose(lat.offset, 0.0)  # y_href = 0 and L = 0
    X = np.array([0.01, 0, 0.2, -0.02, 0, -0.1])
    lateral_cfg = ModelConfig(K1=cfg.K_lateral, K2=cfg.K_lateral, L=0.0, x1_href=0.0, x2_href=0.0)
    np.testing.assert_allclose(lat.zmp(X), zmp_from_eqs_2_to_7(lateral_cfg, X, 1.0), atol=1e-12)


def test_state_matrices_integrate_constant_jerk_exactly():
    T = 1.0 / 60.0
    A, B = state_matrices(T)
    X = np.zeros(6)
    j = np.array([2.0, -3.0])
    for _ in range(60):
        X = A @ X + B @ j
    t = 60 * T
    np.testing.assert_allclose(X[[0, 3]], j * t**3 / 6.0, rtol=1e-12)
    np.testing.assert_allclose(X[[2, 5]], j * t, rtol=1e-12)
    assert pytest.approx(X[3] - X[0]) == DELTA_ROW @ X
