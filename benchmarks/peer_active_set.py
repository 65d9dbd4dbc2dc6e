"""Peer of the MPC benchmark: a hand-written dual active-set solve of the condensed QP.

Not used by the controller (which solves its constrained ticks with DAQP,
:mod:`services.central_mpc.condensed_qp`); ``tandem bench mpc`` times it against DAQP and
OSQP on the same ticks. :class:`ActiveSetAxisMpc` is the controller's :class:`AxisMpc` with
this solve in place of DAQP's.

The condensed problem of :mod:`services.central_mpc.preview` (½ Uᵀ H U + gᵀ U, eq. 18, H
prefactored once per model, U = stacked jerks) with the soft rows of
:mod:`services.central_mpc.qp` — d = G U + f (Δx_c, eq. 20, and the optional ZMPs, m),
penalty ρ Σ dist(d_i, [lo_i, hi_i]) — has the dual

    min_y  ½ yᵀ M y − yᵀ d_unc + Σ_i σ_i(y_i),   −ρ ≤ y ≤ ρ,   M = G H⁻¹ Gᵀ

(σ_i the support function of [lo_i, hi_i], d_unc the rows of the unconstrained solution)
and the primal is recovered as U = U_unc − H⁻¹ Gᵀ y, d = d_unc − M y. The soft bound is the
box |y| ≤ ρ on the multipliers: always feasible.

A primal active-set method on this box-constrained dual (rows added / dropped one at a
time, as in Goldfarb-Idnani) needs a few |F|×|F| solves, |F| = rows held at a bound.
Warm start: the previous tick's multipliers and row modes shifted by one sample (receding
horizon). A result is returned only if the KKT residual is below :data:`KKT_TOL`;
otherwise the caller falls back to PIQP.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeVar

import numpy as np
import numpy.typing as npt

from common.arrays import Array, IndexArray, Int8Array
from common.config import ModelConfig, MpcConfig
from common.model import DELTA_ROW, Axis, AxisModel
from services.central_mpc.axis_mpc import AxisMpc
from services.central_mpc.condensed_qp import Correction
from services.central_mpc.preview import PreviewGains
from services.central_mpc.qp import AxisSolution

KKT_TOL = 1e-9
"""Accepted KKT residual, m (bound rows): the closed form's feasibility tolerance."""

MAX_ITER = 60
"""Active-set iterations before giving up (and falling back to PIQP)."""

Samples = TypeVar("Samples", Array, Int8Array)
"""A warm-start vector: floats (duals) or int8 (modes)."""


@dataclass(frozen=True)
class CondensedRows:
    """The soft rows of one model in condensed form (once per model and row set)."""

    M: Array
    """m×m, G H⁻¹ Gᵀ: how the rows d (m) move per unit multiplier y."""
    W: Array
    """2N×m, H⁻¹ Gᵀ: the jerk correction per multiplier, U = U_unc − W y."""
    SW: Array
    """6N×m, S_u H⁻¹ Gᵀ: the state correction per multiplier."""
    scale: Array
    """(m,) 1/sqrt(diag M): the unit-diagonal scaling of M's sub-blocks (M spans 1e-7…60)."""


def condensed_rows(
    model: AxisModel, gains: PreviewGains, N: int, *, zmp_rows: bool
) -> CondensedRows:
    """Rows [Δx_c,1..N] (+ [p_1,1..N, p_2,1..N] with ``zmp_rows``) of the condensed problem."""
    Su = gains.S_u.reshape(N, 6, 2 * N)
    rows = [np.einsum("b,jbc->jc", DELTA_ROW, Su)]
    if zmp_rows:
        rows += [np.einsum("b,jbc->jc", model.C[i], Su) for i in range(2)]
    G = np.vstack(rows)
    W = gains.H_inv @ G.T
    M = G @ W
    M = 0.5 * (M + M.T)
    return CondensedRows(M=M, W=W, SW=gains.S_u @ W, scale=1.0 / np.sqrt(np.diag(M)))


@dataclass
class DualSolution:
    """Multipliers y of the soft rows and the resulting rows d, m."""

    y: Array
    d: Array
    modes: Int8Array
    """Per row: 0 inactive (y = 0), ±1 held at the upper/lower bound, ±2 violated (y = ±ρ)."""
    iterations: int
    residual: float
    """KKT residual (primal and complementarity), m."""

    @property
    def nonzero(self) -> IndexArray:
        return np.flatnonzero(self.y)


def kkt_residual(d: Array, y: Array, modes: Int8Array, lo: Array, hi: Array, rho: float) -> float:
    """Largest violation of the optimality conditions of the soft rows, m (∞ if y is off)."""
    up, dn = modes > 0, modes < 0
    if np.any(y[up] < 0.0) or np.any(y[dn] > 0.0) or np.any(np.abs(y) > rho * (1 + 1e-12)):
        return np.inf
    r = np.zeros(d.shape)
    held_u, held_l = modes == 1, modes == -1
    r[held_u] = np.abs(d[held_u] - hi[held_u])
    r[held_l] = np.abs(d[held_l] - lo[held_l])
    free = modes == 0
    r[free] = np.maximum(np.maximum(d[free] - hi[free], lo[free] - d[free]), 0.0)
    r[modes == 2] = np.maximum(hi[modes == 2] - d[modes == 2], 0.0)
    r[modes == -2] = np.maximum(d[modes == -2] - lo[modes == -2], 0.0)
    return float(r.max(initial=0.0))


def solve_dual(
    rows: CondensedRows,
    d_unc: Array,
    lo: Array,
    hi: Array,
    rho: float,
    y0: Array | None = None,
    modes0: Int8Array | None = None,
) -> DualSolution | None:
    """Solve the dual above by a primal active-set method on the box −ρ ≤ y ≤ ρ.

    Rows are inactive (y = 0), held at a bound (y free in [0, ρ] or [−ρ, 0], d = bound) or
    saturated (y = ±ρ, the slack carries the violation). Each iteration solves the held
    rows' system, steps to the first multiplier that reaches 0 or ±ρ (fixing it there),
    and when the step is full releases the most violated fixed row: the dual cost drops
    at every step, so no cycling in exact arithmetic. Returns None if not certified
    (KKT residual ≤ :data:`KKT_TOL`) within :data:`MAX_ITER` iterations.

    ``d_unc`` (m,) rows of the unconstrained solution, m; ``lo``/``hi`` their bounds (±inf
    allowed); ``rho`` the slack weight; ``y0``/``modes0`` a warm start (e.g. the previous
    tick shifted, :func:`shifted`).
    """
    M = rows.M
    if y0 is None or modes0 is None:
        y = np.zeros(d_unc.shape)
        modes = np.zeros(d_unc.shape, dtype=np.int8)
    else:
        modes = modes0.copy()
        y = np.where(
            modes > 0, np.clip(y0, 0.0, rho), np.where(modes < 0, np.clip(y0, -rho, 0.0), 0.0)
        )
        y[modes == 2], y[modes == -2] = rho, -rho
    for it in range(1, MAX_ITER + 1):
        nz = np.flatnonzero(y)
        d = d_unc - M[:, nz] @ y[nz] if nz.size else d_unc.copy()
        held = np.flatnonzero(np.abs(modes) == 1)
        if held.size:
            fixed = np.flatnonzero((np.abs(modes) != 1) & (y != 0.0))
            bound = np.where(modes[held] > 0, hi[held], lo[held])
            rhs = d_unc[held] - bound
            if fixed.size:
                rhs -= M[held[:, None], fixed] @ y[fixed]  # = M[np.ix_(held, fixed)]
            s = rows.scale[held]  # unit-diagonal scaling of M_FF
            try:
                target = s * np.linalg.solve(M[held[:, None], held] * np.outer(s, s), s * rhs)
            except np.linalg.LinAlgError:
                return None
            step = target - y[held]
            # largest α ≤ 1 keeping each held multiplier in its interval
            sign = np.sign(modes[held]).astype(float)
            ys, ps = sign * y[held], sign * step  # in [0, ρ]
            with np.errstate(divide="ignore", invalid="ignore"):
                a = np.where(ps < 0.0, -ys / ps, np.where(ps > 0.0, (rho - ys) / ps, np.inf))
            k = int(np.argmin(a))
            if a[k] < 1.0:
                y[held] += a[k] * step
                i = held[k]
                if ps[k] < 0.0:  # the multiplier reached 0: the row leaves its bound
                    y[i], modes[i] = 0.0, 0
                else:  # reached ρ: the row is violated, its slack takes over
                    y[i] = rho * sign[k]
                    modes[i] = 2 * int(sign[k])
                continue
            y[held] = target
            nz = np.flatnonzero(y)
            d = d_unc - M[:, nz] @ y[nz] if nz.size else d_unc.copy()
        # full step: release the most violated fixed row, or stop
        viol = np.zeros(d.shape)
        free = modes == 0
        viol[free] = np.maximum(np.maximum(d[free] - hi[free], lo[free] - d[free]), 0.0)
        viol[modes == 2] = np.maximum(hi[modes == 2] - d[modes == 2], 0.0)
        viol[modes == -2] = np.maximum(d[modes == -2] - lo[modes == -2], 0.0)
        i = int(np.argmax(viol))
        if viol[i] <= KKT_TOL:
            res = kkt_residual(d, y, modes, lo, hi, rho)
            if res <= KKT_TOL:
                return DualSolution(y=y, d=d, modes=modes, iterations=it, residual=res)
            return None
        if modes[i] == 0:
            modes[i] = 1 if d[i] > hi[i] else -1
        else:
            modes[i] = 1 if modes[i] > 0 else -1
    return None


def shifted(values: Samples, N: int) -> Samples:
    """Warm start: each row block (N samples) advanced by one tick, last sample repeated."""
    out = values.reshape(-1, N).copy()
    out[:, :-1] = out[:, 1:]
    return out.reshape(-1)


class ActiveSetAxisMpc(AxisMpc):
    """:class:`AxisMpc` with :func:`solve_dual` (warm-started, certified) as its
    constrained solve instead of DAQP: the controller's path before DAQP, for the benchmark."""

    def __init__(self, model_cfg: ModelConfig, mpc_cfg: MpcConfig, axis: Axis) -> None:
        super().__init__(model_cfg, mpc_cfg, axis)
        self._rows_of: dict[float, CondensedRows] = {}
        self._warm: tuple[Array, Int8Array] | None = None
        self._bound = False

    def solve(
        self,
        x0: npt.ArrayLike,
        zmp_ref: npt.ArrayLike,
        zmp_bounds: tuple[Array, Array] | None = None,
    ) -> AxisSolution:
        """:meth:`AxisMpc.solve`; a tick with no binding row drops the warm start."""
        self._bound = False
        sol = super().solve(x0, zmp_ref, zmp_bounds)
        if not self._bound:
            self._warm = None
        return sol

    @property
    def rows(self) -> CondensedRows:
        """The condensed rows of the current model (computed once per mass)."""
        key = self.model.m0
        if key not in self._rows_of:
            self._rows_of[key] = condensed_rows(
                self.model, self.gains, self.N, zmp_rows=self.qp.zmp_constraints
            )
        return self._rows_of[key]

    def set_mass(self, m0: float) -> bool:
        changed = super().set_mass(m0)
        if changed:
            self._warm = None
        return changed

    def _constrained(self, d: Array, lo: Array, hi: Array) -> Correction | str:
        self._bound = True
        if np.any(lo > hi):
            self._warm = None
            return "invalid_bounds"
        rows, rho = self.rows, self.qp.cfg.bound_slack_weight
        dual = None
        if self._warm is not None:
            y0, modes0 = self._warm
            dual = solve_dual(rows, d, lo, hi, rho, shifted(y0, self.N), shifted(modes0, self.N))
        if dual is None:
            dual = solve_dual(rows, d, lo, hi, rho)
        self._warm = None if dual is None else (dual.y, dual.modes)
        if dual is None:
            return "not_certified"
        nz = dual.nonzero
        y = dual.y[nz]
        return Correction(
            dU=-(rows.W[:, nz] @ y),
            dXs=-(rows.SW[:, nz] @ y),
            multipliers=dual.y,
            iterations=dual.iterations,
        )
