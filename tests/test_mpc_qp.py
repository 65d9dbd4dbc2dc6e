"""The sparse PIQP horizon QP against OSQP, ProxQP and the closed-form preview solution."""

import numpy as np
import osqp
import proxsuite
import pytest
import scipy.sparse as sp

from common.config import ModelConfig, MpcConfig
from common.model import axis_model
from services.central_mpc.axis_mpc import AxisMpc
from services.central_mpc.preview import preview_gains
from services.central_mpc.qp import AxisQp, MpcSolveError


def walking_reference(model, N, shift1=0.02, shift2=0.02):
    x0 = np.array([0.0, 0.0, 0.0, 0.2, 0.0, 0.0])
    ref = np.tile(model.zmp(x0), (N, 1))
    ref[30:, 0] += shift1
    ref[40:, 1] += shift2
    return x0, ref


def test_piqp_matches_closed_form_when_no_constraint_is_active():
    m = axis_model(ModelConfig(), "sagittal", 1.0)
    cfg = MpcConfig(use_delta_bounds=False)
    qp = AxisQp(m, cfg)
    x0, ref = walking_reference(m, qp.N)
    sol = qp.solve(x0, ref)
    U = preview_gains(m, cfg, qp.N).solve(x0, ref, m.offset)
    # jerks reach ~90 m/s³ here; PIQP's eps_abs 1e-9 on the scaled problem gives ~1e-8 relative
    assert np.abs(sol.u - U).max() <= 1e-6 * np.abs(U).max()


@pytest.mark.parametrize("Q_d", [0.0, 1e-3])
def test_piqp_matches_osqp_and_proxqp_with_active_delta_bounds(Q_d):
    m = axis_model(ModelConfig(), "sagittal", 1.0)
    cfg = MpcConfig(Q_d=Q_d, e_minus=-0.01, e_plus=0.01)
    qp = AxisQp(m, cfg)
    x0, ref = walking_reference(m, qp.N, 0.0, 0.03)  # robot 2 far ahead: Δx_c hits e⁺
    sol = qp.solve(x0, ref)
    assert sol.delta_xc.max() == pytest.approx(0.01, abs=1e-7)  # the bound is active
    d = qp.qp_data(x0, ref)
    z_piqp = np.concatenate([sol.u.reshape(qp.N, 2) / qp.jerk_scale, sol.X[1:]], axis=1).ravel()

    # OSQP: one stacked constraint matrix, tight tolerances and polishing
    Aall = sp.vstack([d.A, d.G], format="csc")
    lo = np.concatenate([d.b, d.h_l])
    hi = np.concatenate([d.b, d.h_u])
    o = osqp.OSQP()
    o.setup(sp.triu(d.P, format="csc"), d.c, Aall, lo, hi, eps_abs=1e-11, eps_rel=1e-11,
            max_iter=200000, polishing=True, verbose=False)
    z_osqp = o.solve().x

    # ProxQP dense, same data
    n = d.P.shape[0]
    px = proxsuite.proxqp.dense.QP(n, d.A.shape[0], d.G.shape[0])
    px.settings.eps_abs = 1e-11
    px.settings.verbose = False
    px.init(d.P.toarray(), d.c, d.A.toarray(), d.b, d.G.toarray(), d.h_l, d.h_u)
    px.solve()
    z_prox = px.results.x
    scale = np.abs(z_prox).max()
    assert np.abs(z_piqp - z_prox).max() <= 1e-6 * scale
    assert np.abs(z_osqp - z_prox).max() <= 1e-6 * scale


def test_zmp_constraints_keep_predicted_zmp_inside_bounds():
    m = axis_model(ModelConfig(), "sagittal", 1.0)
    cfg = MpcConfig(zmp_constraints=True, Q_e=1e-3, use_delta_bounds=False)
    qp = AxisQp(m, cfg)
    x0, ref = walking_reference(m, qp.N)
    lo = ref - 0.004
    hi = ref + 0.004
    sol = qp.solve(x0, ref, (lo, hi))
    assert np.all(sol.zmp >= lo - 1e-7) and np.all(sol.zmp <= hi + 1e-7)


def test_infeasible_problem_raises_clear_error():
    m = axis_model(ModelConfig(), "sagittal", 1.0)
    cfg = MpcConfig(zmp_constraints=True)
    qp = AxisQp(m, cfg)
    x0, ref = walking_reference(m, qp.N)
    # the ZMP must be both 1 cm above and below the reference: no solution exists
    with pytest.raises(MpcSolveError) as exc:
        qp.solve(x0, ref, (ref + 0.01, ref - 0.01))
    assert exc.value.status != "solved"
    assert "not solved" in str(exc.value)


def test_screened_solve_equals_forced_qp_solve():
    mc = ModelConfig()
    cfg = MpcConfig()
    screened = AxisMpc(mc, cfg, "sagittal")
    forced = AxisMpc(mc, cfg, "sagittal", always_qp=True)
    x0, ref = walking_reference(screened.model, screened.N, 0.01, 0.01)
    a = screened.solve(x0, ref)
    b = forced.solve(x0, ref)
    np.testing.assert_allclose(a.X[1], b.X[1], atol=1e-8)


def test_mass_change_rebuilds_model_only_above_threshold():
    mpc = AxisMpc(ModelConfig(m0=1.0), MpcConfig(mass_change_threshold=0.05), "sagittal")
    assert not mpc.set_mass(1.04)
    assert mpc.m0 == 1.0
    assert mpc.set_mass(1.5)
    assert mpc.m0 == 1.5
    x0, ref = walking_reference(mpc.model, mpc.N, 0.0, 0.0)
    forced = AxisMpc(ModelConfig(m0=1.5), MpcConfig(), "sagittal", always_qp=True)
    mpc.always_qp = True
    np.testing.assert_allclose(mpc.solve(x0, ref).u, forced.solve(x0, ref).u, rtol=1e-6,
                               atol=1e-6)
