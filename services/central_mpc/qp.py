"""The horizon QP of eqs. 17-20 for one axis, in sparse form, solved with PIQP.

Why sparse: the condensed jerk formulation (eq. 18) multiplies jerks by T³/6 ≈ 8e-7 on
their way to the ZMP, so its Hessian spans many decades and PIQP can stop on it with
"dual infeasible". Here the states are variables too (multiple shooting):

    z = [v_0, X_1, v_1, X_2, …, v_{N−1}, X_N, σ],   u_j = v_j / T   (scaled jerk, m/s² per tick)

    min  Σ_{j=1..N} Q_e‖p_ref,j − (C X_j + offset)‖² + Q_x‖X_j‖² + Q_d Δx_c,j²   (eq. 19)
         + Σ_{j=0..N−1} R‖u_j‖² + ρ Σ_i σ_i
    s.t. X_{j+1} = A X_j + B u_j                                                    (eq. 11)
         e⁻ − σ_j ≤ Δx_c,j ≤ e⁺ + σ_j                                               (eq. 20)
         zmp_lo,j − σ ≤ C X_j + offset ≤ zmp_hi,j + σ  (optional, support polygon)
         σ ≥ 0

Soft bounds (robustness): the measured state can already violate eq. 20 (a foot slip, or
the simulator's robots start farther apart than e⁺ allows); X_1 is then out of reach of
one tick of jerk and the hard problem is infeasible. Each inequality row gets a slack σ_i
(m) with the L1 penalty ρ = ``mpc.bound_slack_weight``: an *exact* penalty — whenever the hard
problem has multipliers below ρ (every feasible tick of the walks here: ≤ 0.07) its
solution is the hard one, σ = 0 — and otherwise the plan returns inside the bound as fast
as the dynamics allow. The problem is always feasible.

Every entry of the KKT matrix is then within a few decades of 1, the matrix is banded,
and its sparsity pattern never changes: one PIQP solver is set up once and each tick only
``update``s the vectors (x0 → b, reference → c, bounds → h); a mass change updates P's
values (same pattern). Every solve's status is checked: anything but solved raises
:class:`MpcSolveError`. This is the reference (and fallback) of the controller's DAQP
solve of the condensed problem (:mod:`services.central_mpc.condensed_qp`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import piqp
import scipy.sparse as sp

from common.arrays import Array
from common.config import MpcConfig
from common.model import DELTA_ROW, AxisModel
from services.central_mpc.preview import stage_cost

NX, NU = 6, 2
NZ = NX + NU  # variables per stage


# structurally non-zero state indices of the stage cost: positions and accelerations
# (C has zero velocity columns); kept fixed so a mass change keeps P's sparsity pattern.
_PATTERN_IDX = (0, 2, 3, 5)


class MpcSolveError(RuntimeError):
    """The QP solver did not return an optimal solution; ``status`` says why."""

    def __init__(self, status: str, detail: str = "") -> None:
        super().__init__(f"MPC QP not solved: {status}{': ' + detail if detail else ''}")
        self.status = status


@dataclass(frozen=True)
class QpData:
    """One tick's QP in PIQP's form: min ½zᵀPz + cᵀz, Az = b, h_l ≤ Gz ≤ h_u (P full).

    z includes the slacks σ (last ``m`` entries); G holds the soft rows and σ ≥ 0."""

    P: sp.csc_matrix
    c: Array
    A: sp.csc_matrix
    b: Array
    G: sp.csc_matrix
    h_l: Array
    h_u: Array


@dataclass(frozen=True)
class AxisSolution:
    """Optimal horizon of one axis, both robots. Frames and units as the model's axis."""

    X: Array
    """(N+1)×6 states X(k)…X(k+N): positions m, velocities m/s, accelerations m/s²."""
    u: Array
    """N×2 jerks u(k)…u(k+N−1), m/s³."""
    zmp: Array
    """N×2 predicted ZMP at k+1…k+N, m."""
    delta_xc: Array
    """(N,) predicted Δx_c at k+1…k+N, m."""
    status: str
    iterations: int
    solve_time_s: float
    """Wall time of the vector update and the solve, s."""
    violation: float = 0.0
    """Largest bound violation of the plan (the largest slack σ), m; 0 when eq. 20 holds."""
    fallback: str | None = None
    """Why the controller's DAQP solve gave no certified optimum and PIQP solved this tick
    (:attr:`services.central_mpc.axis_mpc.AxisMpc.fallback_reasons`); None otherwise."""


def horizon_steps(cfg: MpcConfig, T: float) -> int:
    """N = horizon_s / T, rounded (72 for 1.2 s at 60 Hz)."""
    return max(1, round(cfg.horizon_s / T))


class AxisQp:
    """The sparse horizon QP of one axis, set up once and updated each tick."""

    def __init__(
        self,
        model: AxisModel,
        cfg: MpcConfig,
        N: int | None = None,
        *,
        zmp_constraints: bool | None = None,
    ) -> None:
        self.cfg = cfg
        self.N = horizon_steps(cfg, model.T) if N is None else N
        self.zmp_constraints = cfg.zmp_constraints if zmp_constraints is None else zmp_constraints
        self.jerk_scale = 1.0 / model.T  # u = v / T
        self.model = model
        self.n_rows = (3 if self.zmp_constraints else 1) * self.N
        """Soft inequality rows (= slacks): Δx_c (and both ZMPs) per horizon sample."""
        self.n_stage = NZ * self.N
        self._P = self._hessian(model)
        self._A = self._dynamics(model)
        self._G = self._inequalities(model)
        self.last_z: Array | None = None
        """Full solution vector (stages and slacks) of the last PIQP solve."""
        self._solver = piqp.SparseSolver()
        self._solver.settings.eps_abs = 1e-9
        self._solver.settings.eps_rel = 1e-10
        self._ready = False

    # -- structure (once per model) ------------------------------------------------------

    def _hessian(self, model: AxisModel) -> sp.csc_matrix:
        N, cfg = self.N, self.cfg
        Qs = 2.0 * stage_cost(model, cfg)
        rows, cols, vals = [], [], []
        for j in range(N):
            base = NZ * j
            for a in range(NU):  # R‖u‖² = R/T²‖v‖²
                rows.append(base + a)
                cols.append(base + a)
                vals.append(2.0 * cfg.R * self.jerk_scale**2)
            idx = range(NX) if cfg.Q_x > 0.0 else _PATTERN_IDX
            for a in idx:
                for b in idx:
                    rows.append(base + NU + a)
                    cols.append(base + NU + b)
                    vals.append(Qs[a, b])
        n = NZ * N + self.n_rows  # the slacks enter linearly (zero rows of P)
        # coo → csc keeps explicit zeros, so the pattern is the same for every mass
        return sp.csc_matrix((vals, (rows, cols)), shape=(n, n))

    def _dynamics(self, model: AxisModel) -> sp.csc_matrix:
        N = self.N
        Bs = model.B * self.jerk_scale
        rows, cols, vals = [], [], []

        def block(r0: int, c0: int, M: Array) -> None:
            for a in range(M.shape[0]):
                for b in range(M.shape[1]):
                    if M[a, b] != 0.0:
                        rows.append(r0 + a)
                        cols.append(c0 + b)
                        vals.append(M[a, b])

        for j in range(N):
            r0 = NX * j
            block(r0, NZ * j + NU, np.eye(NX))  # X_{j+1}
            block(r0, NZ * j, -Bs)  # − B u_j
            if j > 0:
                block(r0, NZ * (j - 1) + NU, -model.A)  # − A X_j
        return sp.csc_matrix((vals, (rows, cols)), shape=(NX * N, NZ * N + self.n_rows))

    def _inequalities(self, model: AxisModel) -> sp.csc_matrix:
        """[[G, −I], [G, I], [0, I]]: G x − σ ≤ h_u, G x + σ ≥ h_l, σ ≥ 0 (soft eq. 20)."""
        N = self.N
        per = 3 if self.zmp_constraints else 1
        rows, cols, vals = [], [], []
        for j in range(N):
            c0 = NZ * j + NU
            for b in (0, 3):
                rows.append(per * j)
                cols.append(c0 + b)
                vals.append(DELTA_ROW[b])
            if self.zmp_constraints:
                for i in range(2):
                    for b in _PATTERN_IDX:
                        rows.append(per * j + 1 + i)
                        cols.append(c0 + b)
                        vals.append(model.C[i, b])
        Gx = sp.csc_matrix((vals, (rows, cols)), shape=(per * N, NZ * N))
        eye = sp.identity(self.n_rows, format="csc")
        zero = sp.csc_matrix((self.n_rows, NZ * N))
        return sp.bmat([[Gx, -eye], [Gx, eye], [zero, eye]], format="csc")

    def set_model(self, model: AxisModel) -> None:
        """Switch to another carried mass: same sparsity, new values (mass update)."""
        self.model = model
        self._P = self._hessian(model)
        self._G = self._inequalities(model)
        if self._ready:
            self._solver.update(P=sp.triu(self._P, format="csc"), G=self._G)

    # -- per tick --------------------------------------------------------------------------

    def qp_data(
        self,
        x0: npt.ArrayLike,
        zmp_ref: npt.ArrayLike,
        zmp_bounds: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
    ) -> QpData:
        """The QP for state x0 (6,), ZMP reference (N×2, m) and optional ZMP bounds (N×2 each)."""
        m, cfg, N = self.model, self.cfg, self.N
        x0 = np.asarray(x0, dtype=float)
        r = np.asarray(zmp_ref, dtype=float).reshape(N, 2) - m.offset
        c = np.zeros((N, NZ))
        # linear term of Q_e‖r − C X‖² + Q_d (s·X − L)², times 2 for the ½ of PIQP
        c[:, NU:] = -2.0 * cfg.Q_e * (r @ m.C) - 2.0 * cfg.Q_d * m.L * DELTA_ROW
        b = np.zeros(NX * N)
        b[:NX] = m.A @ x0
        lo_d, hi_d = (cfg.e_minus, cfg.e_plus) if cfg.use_delta_bounds else (-np.inf, np.inf)
        if self.zmp_constraints:
            h_l = np.empty((N, 3))
            h_u = np.empty((N, 3))
            if zmp_bounds is None:
                h_l[:, 1:], h_u[:, 1:] = -np.inf, np.inf
            else:
                h_l[:, 1:] = np.asarray(zmp_bounds[0], dtype=float) - m.offset
                h_u[:, 1:] = np.asarray(zmp_bounds[1], dtype=float) - m.offset
        else:
            h_l = np.empty((N, 1))
            h_u = np.empty((N, 1))
        h_l[:, 0] = lo_d + m.L
        h_u[:, 0] = hi_d + m.L
        if np.any(h_l > h_u):
            raise MpcSolveError("INVALID_BOUNDS", "a lower bound lies above its upper bound")
        nr = self.n_rows
        inf = np.full(nr, np.inf)
        cz = np.concatenate([c.reshape(-1), np.full(nr, self.cfg.bound_slack_weight)])
        hl = np.concatenate([-inf, h_l.reshape(-1), np.zeros(nr)])
        hu = np.concatenate([h_u.reshape(-1), inf, inf])
        return QpData(self._P, cz, self._A, b, self._G, hl, hu)

    def solve(
        self,
        x0: npt.ArrayLike,
        zmp_ref: npt.ArrayLike,
        zmp_bounds: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
    ) -> AxisSolution:
        """Solve the horizon from x0; raises :class:`MpcSolveError` unless PIQP solved it."""
        t0 = time.perf_counter()
        q = self.qp_data(x0, zmp_ref, zmp_bounds)
        s = self._solver
        if not self._ready:
            s.setup(sp.triu(q.P, format="csc"), q.c, q.A, q.b, q.G, q.h_l, q.h_u)
            self._ready = True
        else:
            s.update(c=q.c, b=q.b, h_l=q.h_l, h_u=q.h_u)
        status = s.solve()
        elapsed = time.perf_counter() - t0
        if status != piqp.PIQP_SOLVED:
            raise MpcSolveError(status.name, f"{s.result.info.iter} iterations")
        self.last_z = np.array(s.result.x)
        return self.unpack(
            self.last_z,
            x0,
            status="solved",
            iterations=int(s.result.info.iter),
            solve_time_s=elapsed,
        )

    def unpack(
        self,
        z: npt.ArrayLike,
        x0: npt.ArrayLike,
        *,
        status: str = "solved",
        iterations: int = 0,
        solve_time_s: float = 0.0,
    ) -> AxisSolution:
        """Turn a solution vector z of this QP (slacks optional) into an :class:`AxisSolution`."""
        z = np.asarray(z, dtype=float)
        Z = z[: self.n_stage].reshape(self.N, NZ)
        slack = z[self.n_stage :]
        X = np.vstack([np.asarray(x0, dtype=float), Z[:, NU:]])
        return AxisSolution(
            X=X,
            u=Z[:, :NU] * self.jerk_scale,
            zmp=self.model.zmp(X[1:]),
            delta_xc=self.model.delta_xc(X[1:]),
            status=status,
            iterations=iterations,
            solve_time_s=solve_time_s,
            violation=float(max(slack.max(initial=0.0), 0.0)),
        )
