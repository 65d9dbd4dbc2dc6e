"""One axis of the central MPC: model per carried mass, the soft-bounded QP, its solvers.

Each tick (the QP is the soft-bounded eqs. 17-20 of :mod:`qp`):

1. the prefactored unconstrained solution (:mod:`preview`); if it satisfies every row of
   the QP (eq. 20 and the optional ZMP bounds) it *is* the QP's optimum (convex problem,
   all multipliers zero);
2. otherwise the condensed dual active-set solve of :mod:`active_set` (H⁻¹ and
   M = G H⁻¹ Gᵀ prefactored per mass, warm-started from the previous tick's active rows),
   accepted only with a KKT residual below ``active_set.KKT_TOL``;
3. if that does not certify, PIQP on the sparse QP (status checked:
   :class:`~services.central_mpc.qp.MpcSolveError` unless solved).

``always_qp=True`` goes straight to PIQP (the reference path: benchmarks, tests).
"""

from __future__ import annotations

import time

import numpy as np
import numpy.typing as npt

from common.arrays import Array
from common.config import ModelConfig, MpcConfig
from common.model import Axis, AxisModel, axis_model
from services.central_mpc.active_set import (
    CondensedRows,
    DualSolution,
    condensed_rows,
    shifted,
    solve_dual,
)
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
        self._cache: dict[float, tuple[AxisModel, PreviewGains, CondensedRows]] = {}
        self._cache_size = cache_size
        self.qp = AxisQp(
            axis_model(model_cfg, axis, model_cfg.m0, printed_eq14=printed_eq14), mpc_cfg, self.N
        )
        self.model, self.gains, self.rows = self._entry(model_cfg.m0)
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
        self._d = np.empty(nr)
        self._warm: tuple[Array, np.ndarray] | None = None
        self.fallbacks = 0
        """Ticks the active-set solve did not certify and PIQP solved instead."""

    def _entry(self, m0: float) -> tuple[AxisModel, PreviewGains, CondensedRows]:
        key = round(float(m0), 9)
        if key not in self._cache:
            if len(self._cache) >= self._cache_size:
                self._cache.pop(next(iter(self._cache)))
            model = axis_model(self.model_cfg, self.axis, key, printed_eq14=self.printed_eq14)
            gains = preview_gains(model, self.cfg, self.N)
            rows = condensed_rows(model, gains, self.N, zmp_rows=self.qp.zmp_constraints)
            self._cache[key] = (model, gains, rows)
        return self._cache[key]

    @property
    def m0(self) -> float:
        """Carried mass the model uses, kg."""
        return self.model.m0

    def set_mass(self, m0: float) -> bool:
        """Rebuild the model if m0 moved by more than mpc.mass_change_threshold; True if so."""
        if abs(m0 - self.model.m0) <= self.cfg.mass_change_threshold:
            return False
        self.model, self.gains, self.rows = self._entry(m0)
        self.qp.set_model(self.model)
        self._warm = None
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
        """Rows d of the QP (Δx_c, then both ZMPs), m, for states X(k+1…k+N); sets ZMP bounds."""
        N, m = self.N, self.model
        X = Xs.reshape(N, 6)
        d = self._d
        np.subtract(X[:, 3], X[:, 0], out=d[:N])
        d[:N] -= m.L
        if self.qp.zmp_constraints:
            d[N:] = (X @ m.C.T + m.offset).T.reshape(-1)
            if zmp_bounds is None:
                self._lo[N:], self._hi[N:] = -np.inf, np.inf
            else:
                lo, hi = (np.asarray(b, dtype=float) for b in zmp_bounds)
                self._lo[N:] = lo.T.reshape(-1)
                self._hi[N:] = hi.T.reshape(-1)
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
        if not self.always_qp:
            U, Xs = self._closed_form(x0, zmp_ref)
            d = self._rows(Xs, zmp_bounds)
            lo, hi = self._lo, self._hi
            if np.all(d >= lo - FEASIBILITY_TOL) and np.all(d <= hi + FEASIBILITY_TOL):
                self._warm = None
                return self._solution(x0, U, Xs, "solved_unconstrained", 0, t0)
            dual = self._dual(d, lo, hi)
            if dual is not None:
                nz = dual.nonzero
                y = dual.y[nz]
                U = U - self.rows.W[:, nz] @ y
                Xs = Xs - self.rows.SW[:, nz] @ y
                viol = float(max(np.max(lo - dual.d), np.max(dual.d - hi), 0.0))
                return self._solution(x0, U, Xs, "solved", dual.iterations, t0, viol)
            self.fallbacks += 1
        sol = self.qp.solve(x0, zmp_ref, zmp_bounds)
        self._warm = None
        return AxisSolution(
            X=sol.X,
            u=sol.u,
            zmp=sol.zmp,
            delta_xc=sol.delta_xc,
            status=sol.status,
            iterations=sol.iterations,
            solve_time_s=time.perf_counter() - t0,
            violation=sol.violation,
        )

    def _dual(self, d: Array, lo: Array, hi: Array) -> DualSolution | None:
        """The active-set solve, warm-started from the previous tick's shifted row modes."""
        if np.any(lo > hi):
            return None  # invalid bounds: PIQP's path reports them
        dual = None
        if self._warm is not None:
            y0, modes0 = self._warm
            dual = solve_dual(
                self.rows,
                d,
                lo,
                hi,
                self.qp.cfg.bound_slack_weight,
                shifted(y0, self.N),
                shifted(modes0, self.N),
            )
        if dual is None:
            dual = solve_dual(self.rows, d, lo, hi, self.qp.cfg.bound_slack_weight)
        self._warm = None if dual is None else (dual.y, dual.modes)
        return dual
