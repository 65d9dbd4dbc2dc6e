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


OSQP_TIGHT = dict(
    eps_abs=1e-11,
    eps_rel=1e-11,
    max_iter=200000,
    polishing=True,
    polish_refine_iter=50,
    delta=1e-10,
    verbose=False,
)
"""OSQP settings that pin the solution to ~1e-9 (polishing with extra refinement steps)."""


@pytest.mark.parametrize("Q_d", [0.0, 1e-3])
def test_piqp_matches_osqp_and_proxqp_with_active_delta_bounds(Q_d):
    m = axis_model(ModelConfig(), "sagittal", 1.0)
    cfg = MpcConfig(Q_d=Q_d, e_minus=-0.01, e_plus=0.01)
    qp = AxisQp(m, cfg)
    x0, ref = walking_reference(m, qp.N, 0.0, 0.03)  # robot 2 far ahead: Δx_c hits e⁺
    sol = qp.solve(x0, ref)
    assert sol.delta_xc.max() == pytest.approx(0.01, abs=1e-7)  # the bound is active
    assert sol.violation < 1e-9  # exact penalty: the hard problem is feasible, slacks stay 0
    d = qp.qp_data(x0, ref)
    z_piqp = qp.last_z

    # OSQP: one stacked constraint matrix, tight tolerances and polishing (the slacks enter
    # the cost linearly: OSQP's polish needs more refinement steps to pin them)
    Aall = sp.vstack([d.A, d.G], format="csc")
    lo = np.concatenate([d.b, d.h_l])
    hi = np.concatenate([d.b, d.h_u])
    o = osqp.OSQP()
    o.setup(
        sp.triu(d.P, format="csc"),
        d.c,
        Aall,
        lo,
        hi,
        **OSQP_TIGHT,
    )
    z_osqp = o.solve(raise_error=True).x

    # ProxQP dense, same data
    n = d.P.shape[0]
    px = proxsuite.proxqp.dense.QP(n, d.A.shape[0], d.G.shape[0])
    px.settings.eps_abs = 1e-11
    px.settings.verbose = False
    h_l, h_u = np.maximum(d.h_l, -1e20), np.minimum(d.h_u, 1e20)  # ProxQP's "no bound"
    px.init(d.P.toarray(), d.c, d.A.toarray(), d.b, d.G.toarray(), h_l, h_u)
    px.solve()
    z_prox = px.results.x
    scale = np.abs(z_prox).max()
    assert np.abs(z_piqp - z_prox).max() <= 1e-6 * scale
    assert np.abs(z_osqp - z_prox).max() <= 1e-6 * scale

    # the same QP with hard bounds (slack columns and rows dropped): same solution
    n, nr = qp.n_stage, qp.n_rows
    G = d.G[:nr, :n]
    hard = osqp.OSQP()
    hard.setup(
        sp.triu(d.P[:n, :n], format="csc"),
        d.c[:n],
        sp.vstack([d.A[:, :n], G], "csc"),
        np.concatenate([d.b, d.h_l[nr : 2 * nr]]),
        np.concatenate([d.b, d.h_u[:nr]]),
        # without the slack columns OSQP does not reach 1e-11 in 200,000 iterations; at 1e-9
        # it converges and polishes
        **{**OSQP_TIGHT, "eps_abs": 1e-9, "eps_rel": 1e-9},
    )
    assert np.abs(hard.solve(raise_error=True).x - z_prox[:n]).max() <= 1e-6 * scale

    # the controller's DAQP solve of the condensed problem agrees too
    fast = AxisMpc(ModelConfig(), cfg, "sagittal").solve(x0, ref)
    assert fast.status == "solved" and fast.iterations > 0
    np.testing.assert_allclose(fast.X[1:, [0, 3]], sol.X[1:, [0, 3]], atol=1e-7)
    assert fast.delta_xc.max() == pytest.approx(0.01, abs=1e-9)


def test_zmp_constraints_keep_predicted_zmp_inside_bounds():
    m = axis_model(ModelConfig(), "sagittal", 1.0)
    cfg = MpcConfig(zmp_constraints=True, Q_e=1e-3, use_delta_bounds=False)
    qp = AxisQp(m, cfg)
    x0, ref = walking_reference(m, qp.N)
    lo = ref - 0.004
    hi = ref + 0.004
    sol = qp.solve(x0, ref, (lo, hi))
    assert np.all(sol.zmp >= lo - 1e-7) and np.all(sol.zmp <= hi + 1e-7)


def test_inverted_bounds_raise_clear_error():
    m = axis_model(ModelConfig(), "sagittal", 1.0)
    cfg = MpcConfig(zmp_constraints=True)
    qp = AxisQp(m, cfg)
    x0, ref = walking_reference(m, qp.N)
    # the ZMP must be both 1 cm above and below the reference: a caller error, not softened
    with pytest.raises(MpcSolveError) as exc:
        qp.solve(x0, ref, (ref + 0.01, ref - 0.01))
    assert exc.value.status == "INVALID_BOUNDS"
    assert "not solved" in str(exc.value)
    with pytest.raises(MpcSolveError):
        AxisMpc(ModelConfig(), cfg, "sagittal").solve(x0, ref, (ref + 0.01, ref - 0.01))


def test_solver_status_is_checked():
    m = axis_model(ModelConfig(), "sagittal", 1.0)
    qp = AxisQp(m, MpcConfig(e_minus=-0.01, e_plus=0.01))
    x0, ref = walking_reference(m, qp.N, 0.0, 0.03)
    qp.solve(x0, ref)
    qp._solver.settings.max_iter = 1
    with pytest.raises(MpcSolveError) as exc:
        qp.solve(x0, ref)
    assert exc.value.status == "PIQP_MAX_ITER_REACHED"


@pytest.mark.parametrize("always_qp", [False, True])
@pytest.mark.parametrize("zmp_constraints", [False, True])
def test_state_violating_the_bound_still_solves_and_moves_back_inside(always_qp, zmp_constraints):
    """Δx_c(k) = 8 cm > e⁺ = 5 cm (robots placed too far apart, or a slip): the hard
    eq. 20 is infeasible at k+1; the soft one solves and the pair returns inside."""
    mc, cfg = ModelConfig(), MpcConfig(zmp_constraints=zmp_constraints)
    mpc = AxisMpc(mc, cfg, "sagittal", always_qp=always_qp)
    m = mpc.model
    X = np.array([0.0, 0.0, 0.0, m.L + 0.08, 0.0, 0.0])
    ref = np.tile(m.zmp(X), (mpc.N, 1))  # feet stay under the robots where they are
    bounds = (ref - 0.08, ref + 0.08) if zmp_constraints else None
    first = mpc.solve(X, ref, bounds)
    assert first.status == "solved"
    assert first.violation == pytest.approx(0.03, abs=1e-3)  # X(k+1) cannot be inside yet
    assert np.all(np.diff(first.delta_xc[:20]) <= 1e-9)  # the plan heads back at once
    assert first.delta_xc[-1] <= cfg.e_plus + 1e-9  # and is inside by the horizon's end
    dx = []
    for _ in range(120):  # 2 s closed loop on the model (eq. 11)
        sol = mpc.solve(X, ref, bounds)
        assert sol.status.startswith("solved")
        X = sol.X[1].copy()
        dx.append(float(m.delta_xc(X)))
    assert max(dx[-30:]) <= cfg.e_plus + 1e-9
    assert np.all(np.isfinite(X))


@pytest.mark.parametrize("bound", [0.05, 0.005])
def test_screened_solve_equals_forced_qp_solve(bound):
    mc = ModelConfig()
    cfg = MpcConfig(e_minus=-bound, e_plus=bound)
    screened = AxisMpc(mc, cfg, "sagittal")
    forced = AxisMpc(mc, cfg, "sagittal", always_qp=True)
    x0, ref = walking_reference(screened.model, screened.N, 0.01, 0.01)
    a = screened.solve(x0, ref)
    b = forced.solve(x0, ref)
    # ±5 cm: the closed form is feasible; ±5 mm: a bound binds and DAQP solves
    assert a.status == ("solved_unconstrained" if bound > 0.01 else "solved")
    # PIQP (eps 1e-9 on the scaled sparse problem) leaves ~1e-7 m/s² in the flat
    # acceleration directions: the applied positions agree to the nanometre, the plan to 1 µm
    np.testing.assert_allclose(a.X[1, [0, 3]], b.X[1, [0, 3]], atol=1e-9)
    np.testing.assert_allclose(a.X[1], b.X[1], atol=5e-7)
    np.testing.assert_allclose(a.X[:, [0, 3]], b.X[:, [0, 3]], atol=1e-6)

    def cost(s):  # eq. 19 + the slack penalty
        viol = np.maximum(s.delta_xc - cfg.e_plus, 0) + np.maximum(cfg.e_minus - s.delta_xc, 0)
        return (
            cfg.Q_e * np.sum((ref - s.zmp) ** 2)
            + cfg.R * np.sum(s.u**2)
            + MpcConfig().bound_slack_weight * viol.sum()
        )

    assert cost(a) <= cost(b) + 1e-12  # the certified DAQP optimum is at least as good


def test_mass_change_rebuilds_model_only_above_threshold():
    mpc = AxisMpc(ModelConfig(m0=1.0), MpcConfig(mass_change_threshold=0.05), "sagittal")
    assert not mpc.set_mass(1.04)
    assert mpc.m0 == 1.0
    assert mpc.set_mass(1.5)
    assert mpc.m0 == 1.5
    x0, ref = walking_reference(mpc.model, mpc.N, 0.0, 0.0)
    forced = AxisMpc(ModelConfig(m0=1.5), MpcConfig(), "sagittal", always_qp=True)
    mpc.always_qp = True
    np.testing.assert_allclose(mpc.solve(x0, ref).u, forced.solve(x0, ref).u, rtol=1e-6, atol=1e-6)
