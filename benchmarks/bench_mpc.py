"""Per-tick central MPC time (build + solve), one axis and both, PIQP vs OSQP vs ProxQP.

``python -m benchmarks.bench_mpc [--quick]``

The ticks are those of a closed-loop walk of the linear model (Fig. 10 scenario: robot 2
takes two longer steps, default Δx_c bounds ±5 cm active in the horizon tail), recorded
once; every solver then replays the identical soft-bounded QPs (same P, c, A, b, G, h):

- ``piqp``: services.central_mpc.qp.AxisQp, PIQP sparse, set up once, ``update`` per tick;
- ``controller``: the controller's path (AxisMpc: closed form; if a bound binds, the
  certified condensed active-set solve, warm-started; PIQP only if that does not certify);
- ``osqp``: OSQP on the same sparse QP with hard bounds (same solution, see ``hard``),
  set up once, ``update`` + warm start per tick;
- ``proxqp``: ProxQP sparse on the same hard-bounded QP, set up once, ``update`` per tick;
- ``closed_form``: the prefactored unconstrained solve (the floor; ignores the bounds).

"Build" (the per-tick vectors) is included in every figure. Both axes = sagittal +
lateral solved one after the other, as the controller does.
"""

from __future__ import annotations

import argparse
import platform
import time
from collections.abc import Callable

import numpy as np
import osqp
import proxsuite
import scipy.sparse as sp

from common.config import ModelConfig, MpcConfig
from reproduction.simulation import WalkSpec, pace_footsteps
from services.central_mpc.axis_mpc import AxisMpc
from services.central_mpc.qp import AxisQp, QpData
from services.central_mpc.zmp_reference import zmp_reference, zmp_reference_at


def record_ticks(mc: ModelConfig, cfg: MpcConfig, axis: str, ticks: int) -> list[tuple]:
    """(x0, zmp_ref) of a closed-loop walk on ``axis`` (the solver-independent inputs)."""
    mpc = AxisMpc(mc, cfg, axis, always_qp=True)  # type: ignore[arg-type]
    m, T, N = mpc.model, mc.T, mpc.N
    X = np.array([0.0, 0, 0, m.L, 0, 0])
    feet = [float(f) for f in m.zmp(X)]
    dur = ticks * T
    s1 = pace_footsteps(feet[0], WalkSpec(), dur)
    s2 = pace_footsteps(feet[1], WalkSpec(extra={3: 0.01, 4: 0.01}), dur)
    col = 0 if axis == "sagittal" else 1
    out = []
    for k in range(ticks):
        t = k * T
        ref = np.column_stack(
            [zmp_reference(s1, t, T, N)[:, col], zmp_reference(s2, t, T, N)[:, col]]
        )
        out.append((X.copy(), ref))
        X = mpc.solve(X, ref).X[1].copy()
    return out


def _timeit(fn: Callable[[np.ndarray, np.ndarray], object], ticks: list[tuple]) -> np.ndarray:
    fn(*ticks[0])  # setup / first factorization outside the statistics
    times = np.empty(len(ticks))
    for i, (x0, ref) in enumerate(ticks):
        t0 = time.perf_counter()
        fn(x0, ref)
        times[i] = time.perf_counter() - t0
    return times


def solvers(mc: ModelConfig, cfg: MpcConfig, axis: str) -> dict[str, Callable]:
    """Per-tick solve functions (build + solve) of each solver for one axis."""
    piqp_qp = AxisQp(AxisMpc(mc, cfg, axis).model, cfg)  # type: ignore[arg-type]
    screened = AxisMpc(mc, cfg, axis)  # type: ignore[arg-type]
    closed = AxisMpc(mc, cfg, axis)  # type: ignore[arg-type]
    build = AxisQp(piqp_qp.model, cfg)
    state: dict[str, object] = {}

    def hard(x0: np.ndarray, ref: np.ndarray) -> QpData:
        """The QP with hard bounds (slack columns/rows dropped): every recorded tick is
        feasible and the penalty exact, so the solution is the same; OSQP cannot converge
        on the slacks' linear cost (lateral axis: max_iter at eps 1e-6)."""
        d = build.qp_data(x0, ref)
        n, nr = build.n_stage, build.n_rows
        return QpData(
            d.P[:n, :n], d.c[:n], d.A[:, :n], d.b, d.G[:nr, :n], d.h_l[nr : 2 * nr], d.h_u[:nr]
        )

    def osqp_solve(x0: np.ndarray, ref: np.ndarray) -> np.ndarray:
        d = hard(x0, ref)
        lo = np.concatenate([d.b, d.h_l])
        hi = np.concatenate([d.b, d.h_u])
        if "osqp" not in state:
            o = osqp.OSQP()
            o.setup(
                sp.triu(d.P, format="csc"),
                d.c,
                sp.vstack([d.A, d.G], format="csc"),
                lo,
                hi,
                eps_abs=1e-6,
                eps_rel=1e-6,
                verbose=False,
                warm_starting=True,
                polishing=True,
                max_iter=50000,
            )
            state["osqp"] = o
        o = state["osqp"]
        o.update(q=d.c, l=lo, u=hi)  # type: ignore[attr-defined]
        r = o.solve(raise_error=True)  # type: ignore[attr-defined]
        if r.info.status_val not in (1, 2):
            raise RuntimeError(f"OSQP: {r.info.status}")
        return r.x

    def prox_solve(x0: np.ndarray, ref: np.ndarray) -> np.ndarray:
        d = hard(x0, ref)
        h_l = np.maximum(d.h_l, -1e20)
        h_u = np.minimum(d.h_u, 1e20)
        if "prox" not in state:
            n = d.P.shape[0]
            q = proxsuite.proxqp.sparse.QP(n, d.A.shape[0], d.G.shape[0])
            q.settings.eps_abs = 1e-9
            q.settings.verbose = False
            q.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            q.init(d.P, d.c, d.A, d.b, d.G, h_l, h_u)
            state["prox"] = q
        else:
            state["prox"].update(g=d.c, b=d.b, l=h_l, u=h_u)  # type: ignore[attr-defined]
        q = state["prox"]
        q.solve()  # type: ignore[attr-defined]
        return q.results.x  # type: ignore[attr-defined]

    return {
        "piqp": lambda x0, ref: piqp_qp.solve(x0, ref),
        "controller": lambda x0, ref: screened.solve(x0, ref),
        "osqp": osqp_solve,
        "proxqp": prox_solve,
        "closed_form": lambda x0, ref: closed.unconstrained(x0, ref),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.bench_mpc", description=__doc__)
    p.add_argument("--quick", action="store_true", help="fewer ticks (CI smoke run)")
    a = p.parse_args(argv)
    ticks = 60 if a.quick else 360
    mc, cfg = ModelConfig(), MpcConfig()
    rec = {ax: record_ticks(mc, cfg, ax, ticks) for ax in ("sagittal", "lateral")}
    sv = {ax: solvers(mc, cfg, ax) for ax in rec}
    results: dict[str, dict[str, np.ndarray]] = {}
    for name in sv["sagittal"]:
        one = _timeit(sv["sagittal"][name], rec["sagittal"])
        lat = _timeit(sv["lateral"][name], rec["lateral"])
        results[name] = {"one_axis": one, "both_axes": one + lat}
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    import os

    print(f"machine: nproc={os.cpu_count()} cpu={cpu!r} python={platform.python_version()}")
    q = AxisQp(AxisMpc(mc, cfg, "sagittal").model, cfg)
    print(
        f"problem: N = {q.N} (N·T = {cfg.horizon_s} s at {1 / mc.T:.0f} Hz), "
        f"{q._P.shape[0]} variables ({q.n_rows} slacks), {q._A.shape[0]} equalities, "
        f"{q._G.shape[0]} inequality rows per axis; {ticks} ticks"
    )
    print(f"{'solver':<15}{'1 axis p50':>12}{'p99':>10}{'2 axes p50':>12}{'p99':>10}  ms")
    for name, r in results.items():
        o, b = r["one_axis"] * 1e3, r["both_axes"] * 1e3
        print(
            f"{name:<15}{np.percentile(o, 50):>12.3f}{np.percentile(o, 99):>10.3f}"
            f"{np.percentile(b, 50):>12.3f}{np.percentile(b, 99):>10.3f}"
        )
    piqp_b = np.percentile(results["piqp"]["both_axes"], 50)
    for peer in ("osqp", "proxqp"):
        ratio = np.percentile(results[peer]["both_axes"], 50) / piqp_b
        print(f"ratio {peer}/piqp (both axes, p50): {ratio:.2f}")
    ratio = np.percentile(results["osqp"]["both_axes"], 50) / np.percentile(
        results["controller"]["both_axes"], 50
    )
    print(f"ratio osqp/controller (both axes, p50): {ratio:.2f}")
    ctl = sv["sagittal"]["controller"]
    paths: dict[str, int] = {}
    for x0, ref in rec["sagittal"]:
        st = ctl(x0, ref).status  # type: ignore[attr-defined]
        paths[st] = paths.get(st, 0) + 1
    print(f"controller paths (sagittal): {paths}")
    # mass update cost: a new model (gains + QP values) vs a cached one
    mpc = AxisMpc(mc, cfg, "sagittal")
    t0 = time.perf_counter()
    mpc.set_mass(2.0)
    t_new = time.perf_counter() - t0
    mpc.set_mass(1.0)
    t0 = time.perf_counter()
    mpc.set_mass(2.0)
    t_cached = time.perf_counter() - t0
    print(f"mass update (one axis): new model {t_new * 1e3:.2f} ms, cached {t_cached * 1e3:.3f} ms")
    _bench_zmp_reference(mc, mpc.N)
    return 0


def _bench_zmp_reference(mc: ModelConfig, N: int) -> None:
    """ZMP reference of one robot over the horizon: vectorized vs the per-sample reference.

    Footsteps of the walk above (a window of 7 steps, as the agents publish); p50 of 200
    calls at horizon starts spread over the walk, µs.
    """
    steps = pace_footsteps(0.0, WalkSpec(), 8.0)[:7]
    t_end = max(s.t_end for s in steps)
    starts = np.linspace(0.0, t_end, 200)
    per_sample = [
        lambda t: np.array([zmp_reference_at(steps, t + (j + 1) * mc.T) for j in range(N)]),
        lambda t: zmp_reference(steps, t, mc.T, N),
    ]
    out = []
    for fn in per_sample:
        times = np.empty(starts.size)
        for i, t in enumerate(starts):
            t0 = time.perf_counter()
            fn(float(t))
            times[i] = time.perf_counter() - t0
        out.append(float(np.percentile(times, 50)) * 1e6)
    diff = max(
        float(np.abs(per_sample[0](float(t)) - per_sample[1](float(t))).max()) for t in starts
    )
    print(
        f"zmp_reference (one robot, N = {N}): per-sample {out[0]:.1f} us, vectorized "
        f"{out[1]:.1f} us p50 (x{out[0] / out[1]:.1f}), max difference {diff:.1e} m"
    )


if __name__ == "__main__":
    raise SystemExit(main())
