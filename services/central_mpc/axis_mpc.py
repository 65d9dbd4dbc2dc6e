"""One axis of the central MPC: model per carried mass, the soft-bounded QP, its solvers.

Each tick (the QP is the soft-bounded eqs. 17-20 of :mod:`qp`):

1. the prefactored unconstrained solution (:mod:`preview`); if it satisfies every row of
   the QP (eq. 20 and the optional ZMP bounds) it *is* the QP's optimum (convex problem,
   all multipliers zero);
2. otherwise DAQP on the condensed problem (:mod:`condensed_qp`: one ``daqp.Model`` set up
   per mass, the bounds updated each tick), accepted only when DAQP reports it optimal and
   every multiplier is within the slack weight ρ (then it is the soft problem's optimum);
3. otherwise PIQP on the sparse soft QP (status checked:
   :class:`~services.central_mpc.qp.MpcSolveError` unless solved). Each such tick is
   counted in :attr:`AxisMpc.fallbacks` and, by DAQP's reason, in
   :attr:`AxisMpc.fallback_reasons`.

``always_qp=True`` goes straight to PIQP (the reference path: benchmarks, tests).
"""

from __future__ import annotations

import time
from collections import Counter

import numpy as np
import numpy.typing as npt

from common.arrays import Array
from common.config import ModelConfig, MpcConfig
from common.model import Axis, AxisModel, axis_model
from services.central_mpc.condensed_qp import CondensedQp, Correction
from services.central_mpc.preview import PreviewGains, preview_gains
from services.central_mpc.qp import AxisQp, AxisSolution, horizon_steps

FEASIBILITY_TOL = 1e-9
"""Constraint slack accepted on the closed-form solution, m (far below any physical size)."""


class AxisMpc:
    """The MPC of one axis (``sagittal`` or ``lateral``) with mass updates."""

    def __init__(
        self,
        model_cfg: ModelConfig,
        mpc_cfg: MpcConfig,
        axis: Axis,
        *,
        always_qp: bool = False,
        cache_size: int = 16,
        printed_eq14: bool = False,
    ) -> None:
        self.model_cfg = model_cfg
        self.cfg = mpc_cfg
        self.axis: Axis = axis
        self.always_qp = always_qp
        self.printed_eq14 = printed_eq14  # comparison variant only (docs/paper-reproduction.md)
        self.N = horizon_steps(mpc_cfg, model_cfg.T)
        self._cache: dict[float, tuple[AxisModel, PreviewGains, CondensedQp]] = {}
        self._cache_size = cache_size
        self.qp = AxisQp(
            axis_model(model_cfg, axis, model_cfg.m0, printed_eq14=printed_eq14), mpc_cfg, self.N
        )
        self.model, self.gains, self.condensed = self._entry(model_cfg.m0)
        self.qp.set_model(self.model)
        # bounds of the Δx_c rows (eq. 20), m; the ZMP rows' come with each tick
        N = self.N
        lo_d, hi_d = (
            (mpc_cfg.e_minus, mpc_cfg.e_plus) if mpc_cfg.use_delta_bounds else (-np.inf, np.inf)
        )
        nr = self.qp.n_rows
        self._lo = np.full(nr, -np.inf)
        self._hi = np.full(nr, np.inf)
        self._lo[:N], self._hi[:N] = lo_d, hi_d
        self._lo_d, self._hi_d = lo_d, hi_d
        self._delta_bounds_valid = bool(lo_d <= hi_d)
        self._bounds_valid = self._delta_bounds_valid
        """No lower bound above its upper one (the ZMP rows' checked per tick in :meth:`_rows`)."""
        self._d = np.empty(nr)
        self.fallbacks = 0
        """Ticks with a binding row on which DAQP gave no certified optimum and PIQP solved."""
        self.fallback_reasons: Counter[str] = Counter()
        """:attr:`fallbacks` by DAQP's reason (``condensed_qp.EXIT_NAMES``, ``ABOVE_RHO``)."""

    def _entry(self, m0: float) -> tuple[AxisModel, PreviewGains, CondensedQp]:
        key = round(float(m0), 9)
        if key not in self._cache:
            if len(self._cache) >= self._cache_size:
                self._cache.pop(next(iter(self._cache)))
            model = axis_model(self.model_cfg, self.axis, key, printed_eq14=self.printed_eq14)
            gains = preview_gains(model, self.cfg, self.N)
            qp = CondensedQp(model, gains, self.N, zmp_rows=self.qp.zmp_constraints)
            self._cache[key] = (model, gains, qp)
        return self._cache[key]

    @property
    def m0(self) -> float:
        """Carried mass the model uses, kg."""
        return self.model.m0

    def set_mass(self, m0: float) -> bool:
        """Rebuild the model if m0 moved by more than mpc.mass_change_threshold; True if so."""
        if abs(m0 - self.model.m0) <= self.cfg.mass_change_threshold:
            return False
        self.model, self.gains, self.condensed = self._entry(m0)
        self.qp.set_model(self.model)
        return True

    def unconstrained(self, x0: npt.ArrayLike, zmp_ref: npt.ArrayLike) -> AxisSolution:
        """Closed-form solution of the horizon without constraints."""
        t0 = time.perf_counter()
        x0 = np.asarray(x0, dtype=float)
        U, Xs = self._closed_form(x0, zmp_ref)
        return self._solution(x0, U, Xs, "solved_unconstrained", 0, t0)

    # -- per tick ----------------------------------------------------------------------------

    def _closed_form(self, x0: Array, zmp_ref: npt.ArrayLike) -> tuple[Array, Array]:
        """Stacked jerks U* (2N,), m/s³, and states X(k+1…k+N) (6N,) without constraints."""
        g = self.gains
        r = (np.asarray(zmp_ref, dtype=float) - self.model.offset).reshape(-1)
        U = g.K_x @ x0 + g.K_r @ r + g.k_L
        return U, g.S_x @ x0 + g.S_u @ U

    def _solution(
        self,
        x0: Array,
        U: Array,
        Xs: Array,
        status: str,
        iterations: int,
        t0: float,
        violation: float = 0.0,
    ) -> AxisSolution:
        X = np.empty((self.N + 1, 6))
        X[0] = x0
        X[1:] = Xs.reshape(self.N, 6)
        return AxisSolution(
            X=X,
            u=U.reshape(self.N, 2),
            zmp=self.model.zmp(X[1:]),
            delta_xc=self.model.delta_xc(X[1:]),
            status=status,
            iterations=iterations,
            solve_time_s=time.perf_counter() - t0,
            violation=violation,
        )

    def _rows(self, Xs: Array, zmp_bounds: tuple[Array, Array] | None) -> Array:
        """Rows d of the QP (Δx_c, then both ZMPs), m, for states X(k+1…k+N); sets (and
        checks) the ZMP rows' bounds."""
        N, m = self.N, self.model
        X = Xs.reshape(N, 6)
        d = self._d
        np.subtract(X[:, 3], X[:, 0], out=d[:N])
        d[:N] -= m.L
        if self.qp.zmp_constraints:
            d[N:] = (X @ m.C.T + m.offset).T.reshape(-1)
            if zmp_bounds is None:
                self._lo[N:], self._hi[N:] = -np.inf, np.inf
                self._bounds_valid = self._delta_bounds_valid
            else:
                lo, hi = (np.asarray(b, dtype=float) for b in zmp_bounds)
                self._lo[N:] = lo.T.reshape(-1)
                self._hi[N:] = hi.T.reshape(-1)
                self._bounds_valid = self._delta_bounds_valid and not np.any(lo > hi)
        return d

    def solve(
        self,
        x0: npt.ArrayLike,
        zmp_ref: npt.ArrayLike,
        zmp_bounds: tuple[Array, Array] | None = None,
    ) -> AxisSolution:
        """Optimal horizon from x0 (6,) for the ZMP reference (N×2, m, this axis).

        ``zmp_bounds`` (lower, upper), N×2 each, m, are used with ``mpc.zmp_constraints``.
        Raises :class:`services.central_mpc.qp.MpcSolveError` if PIQP is needed and fails.
        """
        t0 = time.perf_counter()
        x0 = np.asarray(x0, dtype=float)
        fallback: str | None = None
        if not self.always_qp:
            U, Xs = self._closed_form(x0, zmp_ref)
            d = self._rows(Xs, zmp_bounds)
            if self._feasible(d):
                return self._solution(x0, U, Xs, "solved_unconstrained", 0, t0)
            corr = self._constrained(d, self._lo, self._hi)
            if isinstance(corr, Correction):
                U = U + corr.dU
                Xs = Xs + corr.dXs
                # certified: the soft problem's slacks are zero (rows within PRIMAL_TOL)
                return self._solution(x0, U, Xs, "solved", corr.iterations, t0)
            fallback = corr
            self.fallbacks += 1
            self.fallback_reasons[fallback] += 1
        sol = self.qp.solve(x0, zmp_ref, zmp_bounds)
        return AxisSolution(
            X=sol.X,
            u=sol.u,
            zmp=sol.zmp,
            delta_xc=sol.delta_xc,
            status=sol.status,
            iterations=sol.iterations,
            solve_time_s=time.perf_counter() - t0,
            violation=sol.violation,
            fallback=fallback,
        )

    def _feasible(self, d: Array) -> bool:
        """Whether rows ``d`` (m) satisfy their bounds within :data:`FEASIBILITY_TOL`."""
        if self.qp.zmp_constraints:
            lo, hi = self._lo, self._hi
            return bool(np.all(d >= lo - FEASIBILITY_TOL) and np.all(d <= hi + FEASIBILITY_TOL))
        # Δx_c rows only: one bound pair for all (the same comparisons, as two reductions)
        return bool(
            d.min() >= self._lo_d - FEASIBILITY_TOL and d.max() <= self._hi_d + FEASIBILITY_TOL
        )

    def _constrained(self, d: Array, lo: Array, hi: Array) -> Correction | str:
        """DAQP's certified correction of the closed form for rows ``d`` (m) and bounds
        ``lo``/``hi`` (m), or the reason it gives none (the caller counts it, PIQP solves)."""
        if not self._bounds_valid:
            return "invalid_bounds"  # PIQP's path reports them (MpcSolveError)
        out = self.condensed.solve(d, lo, hi, self.qp.cfg.bound_slack_weight)
        return out if isinstance(out, Correction) else out.reason
