"""One axis of the central MPC: model per carried mass, the PIQP QP, the closed form.

Each tick first evaluates the prefactored unconstrained solution (:mod:`preview`); if it
satisfies every constraint of the QP (eq. 20 and the optional ZMP bounds) it *is* the QP's
optimum (convex problem, all multipliers zero), so PIQP is only called when a constraint
would be violated. ``always_qp=True`` skips that shortcut (benchmarks, tests).
"""

from __future__ import annotations

import time

import numpy as np
import numpy.typing as npt

from common.config import ModelConfig, MpcConfig
from common.model import Axis, AxisModel, axis_model
from services.central_mpc.preview import PreviewGains, preview_gains
from services.central_mpc.qp import AxisQp, AxisSolution, horizon_steps

Array = npt.NDArray[np.float64]

FEASIBILITY_TOL = 1e-9
"""Constraint slack accepted on the closed-form solution, m (far below any physical size)."""


class AxisMpc:
    """The MPC of one axis (``sagittal`` or ``lateral``) with mass updates."""

    def __init__(
        self, model_cfg: ModelConfig, mpc_cfg: MpcConfig, axis: Axis,
        *, always_qp: bool = False, cache_size: int = 16, printed_eq14: bool = False,
    ) -> None:
        self.model_cfg = model_cfg
        self.cfg = mpc_cfg
        self.axis: Axis = axis
        self.always_qp = always_qp
        self.printed_eq14 = printed_eq14  # comparison variant only (docs/paper-reproduction.md)
        self.N = horizon_steps(mpc_cfg, model_cfg.T)
        self._cache: dict[float, tuple[AxisModel, PreviewGains]] = {}
        self._cache_size = cache_size
        self.model, self.gains = self._entry(model_cfg.m0)
        self.qp = AxisQp(self.model, mpc_cfg, self.N)

    def _entry(self, m0: float) -> tuple[AxisModel, PreviewGains]:
        key = round(float(m0), 9)
        if key not in self._cache:
            if len(self._cache) >= self._cache_size:
                self._cache.pop(next(iter(self._cache)))
            model = axis_model(self.model_cfg, self.axis, key, printed_eq14=self.printed_eq14)
            self._cache[key] = (model, preview_gains(model, self.cfg, self.N))
        return self._cache[key]

    @property
    def m0(self) -> float:
        """Carried mass the model uses, kg."""
        return self.model.m0

    def set_mass(self, m0: float) -> bool:
        """Rebuild the model if m0 moved by more than mpc.mass_change_threshold; True if so."""
        if abs(m0 - self.model.m0) <= self.cfg.mass_change_threshold:
            return False
        self.model, self.gains = self._entry(m0)
        self.qp.set_model(self.model)
        return True

    def unconstrained(self, x0: npt.ArrayLike, zmp_ref: npt.ArrayLike) -> AxisSolution:
        """Closed-form solution of the horizon without constraints."""
        t0 = time.perf_counter()
        u = self.gains.solve(x0, zmp_ref, self.model.offset)
        X = np.vstack([np.asarray(x0, dtype=float), self.gains.rollout(x0, u)])
        return AxisSolution(
            X=X, u=u, zmp=self.model.zmp(X[1:]), delta_xc=self.model.delta_xc(X[1:]),
            status="solved_unconstrained", iterations=0,
            solve_time_s=time.perf_counter() - t0,
        )

    def _feasible(self, sol: AxisSolution, bounds: tuple[Array, Array] | None) -> bool:
        c = self.cfg
        if c.use_delta_bounds and (
            sol.delta_xc.min() < c.e_minus - FEASIBILITY_TOL
            or sol.delta_xc.max() > c.e_plus + FEASIBILITY_TOL
        ):
            return False
        if self.qp.zmp_constraints and bounds is not None:
            lo, hi = bounds
            if np.any(sol.zmp < lo - FEASIBILITY_TOL) or np.any(sol.zmp > hi + FEASIBILITY_TOL):
                return False
        return True

    def solve(
        self, x0: npt.ArrayLike, zmp_ref: npt.ArrayLike,
        zmp_bounds: tuple[Array, Array] | None = None,
    ) -> AxisSolution:
        """Optimal horizon from x0 (6,) for the ZMP reference (N×2, m, this axis).

        Raises :class:`services.central_mpc.qp.MpcSolveError` if PIQP fails.
        """
        t0 = time.perf_counter()
        if not self.always_qp:
            sol = self.unconstrained(x0, zmp_ref)
            if self._feasible(sol, zmp_bounds):
                return sol
        sol = self.qp.solve(x0, zmp_ref, zmp_bounds)
        return AxisSolution(
            X=sol.X, u=sol.u, zmp=sol.zmp, delta_xc=sol.delta_xc, status=sol.status,
            iterations=sol.iterations, solve_time_s=time.perf_counter() - t0,
        )
