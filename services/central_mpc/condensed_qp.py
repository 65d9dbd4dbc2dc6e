"""The constrained solve of the horizon QP (eqs. 17-20) on the condensed problem, with DAQP.

The condensed problem of :mod:`preview` is ½ Uᵀ H U + gᵀ U (eq. 18, U the stacked jerks,
m/s³, H prefactored once per model) with the rows d = G U + f of :mod:`qp` (Δx_c, eq. 20,
and the optional ZMPs, m). Written in the correction ΔU = U − U_unc from the closed-form
solution U_unc = −H⁻¹ g, the cost is ½ ΔUᵀ H ΔU (+ a constant) and the rows are
d = d_unc + G ΔU, so the per-tick data are the row bounds alone:

    min ½ ΔUᵀ H ΔU   s.t.   lo − d_unc ≤ G ΔU ≤ hi − d_unc

DAQP (a dual active-set solver made for MPC: dense H, its Cholesky factor and G R⁻¹ kept
from the set-up) solves it; one ``daqp.Model`` is set up per model (carried mass) and each
tick only ``update`` s the bounds. DAQP starts every solve from the previous one's active
set, the receding horizon's warm start.

This is the *hard*-bounded problem; :mod:`qp` softens each row with an L1 penalty
ρ = ``mpc.bound_slack_weight``. The penalty is exact: where the hard problem is feasible
and every multiplier satisfies |λ_i| ≤ ρ, the soft problem's optimality conditions hold
with zero slack and the same multipliers, so the two optima are one. :meth:`CondensedQp.solve`
returns a solution only with that certificate (DAQP optimal, max |λ| ≤ ρ); otherwise it says
why (:class:`Unsolved`) and the caller solves the soft problem with PIQP. A state already
outside the bound (a slip's first ticks) reaches it only with an enormous first jerk, so
the multipliers exceed ρ; bounds that cannot all hold make the hard problem infeasible.
Both go to PIQP.
"""

from __future__ import annotations

from dataclasses import dataclass

import daqp
import numpy as np

from common.arrays import Array
from common.model import DELTA_ROW, AxisModel
from services.central_mpc.preview import PreviewGains

PRIMAL_TOL = 1e-9
"""DAQP's primal feasibility tolerance on the rows, m (the closed form's feasibility tolerance)."""

DAQP_INF = 1e30
"""DAQP's "no bound"; infinite bounds are passed as ±this."""

EXIT_OPTIMAL = 1
"""DAQP's exit flag of an optimal solution."""

EXIT_NAMES = {
    2: "soft_optimal",
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration_limit",
    -5: "nonconvex",
    -6: "overdetermined_initial_active_set",
    -7: "time_limit",
    -8: "unsupported",
}
"""DAQP's exit flags other than optimal, by the name a fallback is counted under."""

ABOVE_RHO = "multiplier_above_slack_weight"
"""Why a hard optimum is refused: a multiplier exceeds ρ, so it is not the soft optimum."""


def condensed_rows(model: AxisModel, gains: PreviewGains, N: int, *, zmp_rows: bool) -> Array:
    """G (m×2N): rows [Δx_c,1..N] (+ [p_1,1..N, p_2,1..N] with ``zmp_rows``) per unit jerk, m.

    Row order matches :meth:`services.central_mpc.axis_mpc.AxisMpc._rows` and the slack
    order of :class:`services.central_mpc.qp.AxisQp`."""
    Su = gains.S_u.reshape(N, 6, 2 * N)
    rows = [np.einsum("b,jbc->jc", DELTA_ROW, Su)]
    if zmp_rows:
        rows += [np.einsum("b,jbc->jc", model.C[i], Su) for i in range(2)]
    return np.vstack(rows)


@dataclass(frozen=True)
class Correction:
    """A certified constrained solution: U = U_unc + dU."""

    dU: Array
    """(2N,) jerk correction from the closed-form solution, m/s³."""
    dXs: Array
    """(6N,) state correction S_u dU of X(k+1…k+N) (eq. 11), m, m/s, m/s² (from λ)."""
    multipliers: Array
    """(m,) DAQP's λ of the rows (> 0 at an upper bound, < 0 at a lower one)."""
    iterations: int


@dataclass(frozen=True)
class Unsolved:
    """DAQP gave no certified solution; ``reason`` names why (one of :data:`EXIT_NAMES`'
    values, or :data:`ABOVE_RHO`)."""

    reason: str


class CondensedQp:
    """The hard-bounded condensed problem of one model, set up once in a ``daqp.Model``."""

    def __init__(self, model: AxisModel, gains: PreviewGains, N: int, *, zmp_rows: bool) -> None:
        self.G = condensed_rows(model, gains, N, zmp_rows=zmp_rows)
        self._state_per_row = -(gains.S_u @ (gains.H_inv @ self.G.T)).T
        """m×6N: row i is the state correction X(k+1…k+N) per unit multiplier λ_i
        (dU = −H⁻¹ Gᵀ λ from H dU + Gᵀ λ = 0, dX = S_u dU); 1-3 rows are active per tick."""
        m, n = self.G.shape
        self._cold = np.zeros(m, dtype=np.intc)
        """DAQP's row senses with no row active (inequalities, none held)."""
        self._daqp = daqp.Model()
        self._daqp.settings = {"primal_tol": PRIMAL_TOL}
        flag, _ = self._daqp.setup(
            np.ascontiguousarray(gains.H),
            np.zeros(n),
            np.ascontiguousarray(self.G),
            np.full(m, DAQP_INF),
            np.full(m, -DAQP_INF),
        )
        if flag < 0:
            raise ValueError(f"DAQP set-up failed (exit flag {flag}): H not positive definite?")

    def solve(self, d_unc: Array, lo: Array, hi: Array, rho: float) -> Correction | Unsolved:
        """The soft-bounded optimum for rows ``d_unc`` (m,) of the closed-form solution and
        bounds ``lo``/``hi`` (m, ±inf allowed, ``lo ≤ hi``: the caller checks, DAQP does
        not), if DAQP certifies it (see the module)."""
        upper = np.subtract(hi, d_unc)
        lower = np.subtract(lo, d_unc)
        np.minimum(upper, DAQP_INF, out=upper)
        np.maximum(lower, -DAQP_INF, out=lower)
        self._daqp.update(bupper=upper, blower=lower)
        dU, _, flag, info = self._daqp.solve()
        if flag != EXIT_OPTIMAL:
            self._daqp.update(sense=self._cold)  # no warm start from a failed solve
            return Unsolved(EXIT_NAMES.get(int(flag), f"exit_{int(flag)}"))
        lam = info["lam"]
        active = np.flatnonzero(lam)
        if active.size and float(np.abs(lam[active]).max()) > rho:
            return Unsolved(ABOVE_RHO)
        return Correction(
            dU=dU,
            dXs=lam[active] @ self._state_per_row[active],
            multipliers=lam,
            iterations=int(info["iterations"]),
        )
