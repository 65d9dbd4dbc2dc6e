"""The controller's constrained solve (DAQP on the condensed QP) against PIQP, its fallback.

PIQP on the sparse soft QP (services/central_mpc/qp.py) is the reference: on every problem
where a bound binds, DAQP's plan equals PIQP's and its cost is at least as low; where DAQP
gives no certified optimum (forced here), PIQP solves the tick and the fallback is counted.
"""

import numpy as np
import pytest

from common.config import ModelConfig, MpcConfig
from services.central_mpc.axis_mpc import AxisMpc
from services.central_mpc.condensed_qp import ABOVE_RHO, CondensedQp, Correction, Unsolved
from services.central_mpc.qp import AxisSolution


def _walk(mpc: AxisMpc, shift1: float, shift2: float) -> tuple[np.ndarray, np.ndarray]:
    """A standing pair whose feet step forward by shift1 / shift2 (m) later in the horizon."""
    x0 = np.array([0.0, 0.0, 0.0, mpc.model.L, 0.0, 0.0])
    ref = np.tile(mpc.model.zmp(x0), (mpc.N, 1))
    ref[30:, 0] += shift1
    ref[40:, 1] += shift2
    return x0, ref


def _cost(s: AxisSolution, ref: np.ndarray, cfg: MpcConfig, lo=None, hi=None) -> float:
    """Eq. 19 (Q_e, R, Q_d; Q_x = 0) plus the slack penalty ρ Σ dist(row, bounds)."""
    viol = np.maximum(s.delta_xc - cfg.e_plus, 0) + np.maximum(cfg.e_minus - s.delta_xc, 0)
    pen = viol.sum()
    if lo is not None:
        pen += (np.maximum(s.zmp - hi, 0) + np.maximum(lo - s.zmp, 0)).sum()
    return float(
        cfg.Q_e * np.sum((ref - s.zmp) ** 2)
        + cfg.R * np.sum(s.u**2)
        + cfg.Q_d * np.sum(s.delta_xc**2)
        + cfg.bound_slack_weight * pen
    )


CASES = {
    # Δx_c bound ±5 mm: robot 2 steps 2 cm ahead of robot 1, eq. 20 binds over the tail
    "delta_5mm": (MpcConfig(e_minus=-0.005, e_plus=0.005), (0.0, 0.02), None),
    # ±1 cm with Q_d: both step, robot 2 farther
    "delta_1cm_Qd": (MpcConfig(Q_d=1e-3, e_minus=-0.01, e_plus=0.01), (0.01, 0.03), None),
    # tight support: each ZMP within ±4 mm of its reference while the feet step 2 cm
    "zmp_4mm": (MpcConfig(zmp_constraints=True, use_delta_bounds=False), (0.02, 0.02), 0.004),
    # both at once
    "zmp_and_delta": (
        MpcConfig(zmp_constraints=True, e_minus=-0.01, e_plus=0.01),
        (0.0, 0.03),
        0.008,
    ),
}


@pytest.mark.parametrize("case", CASES)
def test_daqp_equals_piqp_where_bounds_bind(case: str) -> None:
    cfg, (s1, s2), half_width = CASES[case]
    fast = AxisMpc(ModelConfig(), cfg, "sagittal")
    ref_qp = AxisMpc(ModelConfig(), cfg, "sagittal", always_qp=True)
    x0, ref = _walk(fast, s1, s2)
    bounds = None if half_width is None else (ref - half_width, ref + half_width)
    a = fast.solve(x0, ref, bounds)
    b = ref_qp.solve(x0, ref, bounds)
    assert a.status == "solved" and a.iterations > 0  # a bound binds, DAQP solved it
    assert fast.fallbacks == 0 and a.fallback is None
    # the bound is reached, not crossed
    if half_width is not None:
        lo, hi = bounds
        assert np.any(np.isclose(a.zmp, hi, atol=1e-9) | np.isclose(a.zmp, lo, atol=1e-9))
        assert np.all(a.zmp <= hi + 1e-9) and np.all(a.zmp >= lo - 1e-9)
    if cfg.use_delta_bounds:
        assert np.all(np.abs(a.delta_xc) <= cfg.e_plus + 1e-9)
    # PIQP's eps 1e-9 on the scaled sparse problem: the applied positions agree to the
    # nanometre, the plan's positions to 0.1 µm, its states to 1 µm (flat R = 1e-6 directions)
    np.testing.assert_allclose(a.X[1, [0, 3]], b.X[1, [0, 3]], atol=1e-9)
    np.testing.assert_allclose(a.X[:, [0, 3]], b.X[:, [0, 3]], atol=1e-7)
    np.testing.assert_allclose(a.X, b.X, atol=1e-6)
    lo, hi = bounds if bounds is not None else (None, None)
    assert _cost(a, ref, cfg, lo, hi) <= _cost(b, ref, cfg, lo, hi) + 1e-12


def test_daqp_solution_satisfies_the_kkt_conditions_to_machine_precision() -> None:
    """Independently of PIQP's tolerance: H dU + Gᵀλ = 0, λ only on rows at their bound,
    of the bound's sign and within ρ; the returned states are the rollout of the jerks."""
    cfg = MpcConfig(e_minus=-0.005, e_plus=0.005)
    mpc = AxisMpc(ModelConfig(), cfg, "sagittal")
    x0, ref = _walk(mpc, 0.0, 0.02)
    _U, Xs = mpc._closed_form(x0, ref)
    d = mpc._rows(Xs, None).copy()
    out = mpc.condensed.solve(d, mpc._lo, mpc._hi, cfg.bound_slack_weight)
    assert isinstance(out, Correction)
    H, G, lam = mpc.gains.H, mpc.condensed.G, out.multipliers
    assert np.abs(H @ out.dU + G.T @ lam).max() <= 1e-12 * np.abs(G.T @ lam).max()
    rows = d + G @ out.dU
    active = np.flatnonzero(lam)
    assert active.size > 0
    at_hi, at_lo = lam > 0, lam < 0
    np.testing.assert_allclose(rows[at_hi], cfg.e_plus, atol=1e-12)
    np.testing.assert_allclose(rows[at_lo], cfg.e_minus, atol=1e-12)
    assert np.all(rows <= cfg.e_plus + 1e-12) and np.all(rows >= cfg.e_minus - 1e-12)
    assert np.abs(lam).max() <= cfg.bound_slack_weight
    np.testing.assert_allclose(out.dXs, mpc.gains.S_u @ out.dU, atol=1e-12)


def _force_daqp_failure(mpc: AxisMpc) -> None:
    mpc.condensed._daqp.settings = {"iter_limit": 0}  # DAQP stops at once: not optimal


def test_a_daqp_failure_falls_back_to_piqp_and_is_counted() -> None:
    cfg = MpcConfig(e_minus=-0.005, e_plus=0.005)
    mpc = AxisMpc(ModelConfig(), cfg, "sagittal")
    reference = AxisMpc(ModelConfig(), cfg, "sagittal", always_qp=True)
    x0, ref = _walk(mpc, 0.0, 0.02)
    _force_daqp_failure(mpc)
    out = mpc.condensed.solve(
        mpc._rows(mpc._closed_form(x0, ref)[1], None).copy(),
        mpc._lo,
        mpc._hi,
        cfg.bound_slack_weight,
    )
    assert out == Unsolved("iteration_limit")
    sol = mpc.solve(x0, ref)
    want = reference.solve(x0, ref)
    assert sol.status == "solved" and sol.fallback == "iteration_limit"
    assert mpc.fallbacks == 1 and mpc.fallback_reasons == {"iteration_limit": 1}
    np.testing.assert_array_equal(sol.X, want.X)  # PIQP's own answer
    # DAQP back to its settings: the next tick is DAQP's again (cold start after the failure)
    mpc.condensed._daqp.settings = {"iter_limit": 10000}
    again = mpc.solve(x0, ref)
    assert again.fallback is None and again.iterations > 0
    assert mpc.fallbacks == 1


def test_multipliers_above_the_slack_weight_fall_back_to_the_soft_problem() -> None:
    """A slip: Δx_c(k) 3 cm beyond e⁺. The hard problem is feasible only with an enormous
    first jerk (multipliers far above ρ); its optimum is not the soft one, so PIQP solves."""
    mc, cfg = ModelConfig(), MpcConfig()
    mpc = AxisMpc(mc, cfg, "sagittal")
    reference = AxisMpc(mc, cfg, "sagittal", always_qp=True)
    X = np.array([0.0, 0.0, 0.0, mpc.model.L + cfg.e_plus + 0.03, 0.0, 0.0])
    ref = np.tile(mpc.model.zmp(X), (mpc.N, 1))
    sol = mpc.solve(X, ref)
    assert sol.fallback == ABOVE_RHO and mpc.fallback_reasons == {ABOVE_RHO: 1}
    assert sol.violation == pytest.approx(0.03, abs=1e-3)  # the soft plan: X(k+1) still out
    np.testing.assert_array_equal(sol.X, reference.solve(X, ref).X)


def test_bounds_that_cannot_all_hold_fall_back_to_the_soft_problem() -> None:
    """Δx_c within ±1 cm and each ZMP within ±6 mm of a reference that steps robot 2 by
    3 cm: no plan satisfies both, DAQP reports the hard problem infeasible, PIQP solves the
    soft one (a slack takes the 9 mm)."""
    cfg = MpcConfig(zmp_constraints=True, e_minus=-0.01, e_plus=0.01)
    mpc = AxisMpc(ModelConfig(), cfg, "sagittal")
    reference = AxisMpc(ModelConfig(), cfg, "sagittal", always_qp=True)
    x0, ref = _walk(mpc, 0.0, 0.03)
    bounds = (ref - 0.006, ref + 0.006)
    sol = mpc.solve(x0, ref, bounds)
    assert sol.fallback == "infeasible" and mpc.fallbacks == 1
    assert sol.violation == pytest.approx(0.009, abs=1e-3)
    np.testing.assert_array_equal(sol.X, reference.solve(x0, ref, bounds).X)


def test_each_mass_has_its_own_daqp_model_set_up_once() -> None:
    mpc = AxisMpc(ModelConfig(m0=1.0), MpcConfig(e_minus=-0.005, e_plus=0.005), "sagittal")
    first = mpc.condensed
    assert isinstance(first, CondensedQp)
    assert mpc.set_mass(2.0) and mpc.condensed is not first
    assert mpc.set_mass(1.0) and mpc.condensed is first  # cached with its model
    x0, ref = _walk(mpc, 0.0, 0.02)
    forced = AxisMpc(ModelConfig(m0=1.0), mpc.cfg, "sagittal", always_qp=True)
    np.testing.assert_allclose(mpc.solve(x0, ref).X[1], forced.solve(x0, ref).X[1], atol=5e-7)


def test_the_benchmarks_peer_active_set_gives_daqps_plans_on_the_walk() -> None:
    """``tandem bench mpc`` times DAQP against the previous hand-written active set: on the
    walk's ticks where the Δx_c bound binds both give the same plan (to 1e-11 m/s³)."""
    from benchmarks.bench_mpc import QUICK, record_ticks
    from benchmarks.peer_active_set import ActiveSetAxisMpc

    mc, cfg = ModelConfig(), MpcConfig()
    ticks = record_ticks(mc, cfg, "sagittal", QUICK.start + 20)[QUICK.start :]
    daqp_mpc, peer = AxisMpc(mc, cfg, "sagittal"), ActiveSetAxisMpc(mc, cfg, "sagittal")
    for x0, ref in ticks:
        a, b = daqp_mpc.solve(x0, ref), peer.solve(x0, ref)
        assert a.status == b.status == "solved" and a.iterations > 0
        np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-11)
        np.testing.assert_allclose(a.X, b.X, rtol=0, atol=1e-12)
    assert daqp_mpc.fallbacks == peer.fallbacks == 0
