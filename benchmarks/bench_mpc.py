"""Per-tick central MPC time (build + solve), one axis and both: DAQP against its peers.

``python -m benchmarks.bench_mpc [--quick]``

The ticks are those of a closed-loop walk of the linear model (Fig. 10 scenario: robot 2
takes two longer steps; the default Δx_c bounds ±5 cm bind on the sagittal axis from tick
~105 on), recorded once; every solver then replays the identical soft-bounded QPs (same P,
c, A, b, G, h). The full run times ticks 0-359 (unconstrained and constrained); ``--quick``
times ticks 120-239, every one of which has a binding bound, so it measures the
constrained solve.

- ``daqp``: the controller's path (AxisMpc: closed form; if a bound binds, DAQP on the
  condensed problem, one ``daqp.Model`` set up per mass; PIQP only if DAQP does not
  certify);
- ``active_set``: the same path with the hand-written dual active set of
  :mod:`benchmarks.peer_active_set` (warm-started, certified) in DAQP's place;
- ``piqp``: services.central_mpc.qp.AxisQp, PIQP sparse, set up once, ``update`` per tick
  (the reference and the fallback);
- ``osqp``: OSQP on the same sparse QP with hard bounds (same solution, see ``hard``),
  set up once, ``update`` + warm start per tick;
- ``proxqp``: ProxQP sparse on the same hard-bounded QP, set up once, ``update`` per tick;
- ``closed_form``: the prefactored unconstrained solve (the floor; ignores the bounds).

"Build" (the per-tick vectors) is included in every figure. Both axes = sagittal +
lateral solved one after the other, as the controller does. The solvers take turns tick by
tick (each its own warm start), so a change of the machine's load reaches them alike.
A last part replays a slip (Δx_c 3 cm beyond e⁺: the hard problem is infeasible, DAQP
says so and PIQP solves) and counts each path's fallbacks.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

import numpy as np
import osqp
import proxsuite
import scipy.sparse as sp

from benchmarks.machine import machine_summary
from benchmarks.peer_active_set import ActiveSetAxisMpc
from common.config import ModelConfig, MpcConfig
from reproduction.simulation import WalkSpec, pace_footsteps
from services.central_mpc.axis_mpc import AxisMpc
from services.central_mpc.qp import AxisQp, QpData
from services.central_mpc.zmp_reference import zmp_reference, zmp_reference_at

Tick = tuple[np.ndarray, np.ndarray]
"""(x0 (6,), zmp_ref (N×2)) of one tick, m (the solver-independent inputs)."""

QUICK = slice(120, 240)
"""Ticks of ``--quick``: the pair rides the Δx_c bound on every one (sagittal)."""


def record_ticks(mc: ModelConfig, cfg: MpcConfig, axis: str, ticks: int) -> list[Tick]:
    """(x0, zmp_ref) of a closed-loop walk on ``axis``, solved by PIQP (the reference)."""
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


def slip_ticks(mc: ModelConfig, cfg: MpcConfig, ticks: int) -> list[Tick]:
    """A sagittal slip: robot 2 stands 3 cm beyond e⁺ (the hard eq. 20 is infeasible at
    k+1) and the pair returns inside the bound on the soft problem (PIQP, closed loop)."""
    mpc = AxisMpc(mc, cfg, "sagittal", always_qp=True)
    X = np.array([0.0, 0.0, 0.0, mpc.model.L + cfg.e_plus + 0.03, 0.0, 0.0])
    ref = np.tile(mpc.model.zmp(X), (mpc.N, 1))  # feet stay under the robots
    out = []
    for _ in range(ticks):
        out.append((X.copy(), ref))
        X = mpc.solve(X, ref).X[1].copy()
    return out


def solvers(mc: ModelConfig, cfg: MpcConfig, axis: str) -> dict[str, Callable]:
    """Per-tick solve functions (build + solve) of each solver for one axis."""
    piqp_qp = AxisQp(AxisMpc(mc, cfg, axis).model, cfg)  # type: ignore[arg-type]
    ctl = AxisMpc(mc, cfg, axis)  # type: ignore[arg-type]
    peer = ActiveSetAxisMpc(mc, cfg, axis)  # type: ignore[arg-type]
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
        "daqp": ctl.solve,
        "active_set": peer.solve,
        "piqp": piqp_qp.solve,
        "osqp": osqp_solve,
        "proxqp": prox_solve,
        "closed_form": closed.unconstrained,
    }


def time_interleaved(
    sv: dict[str, dict[str, Callable]], rec: dict[str, list[Tick]]
) -> dict[str, dict[str, np.ndarray]]:
    """Per solver, per axis: wall time of each tick, s. Tick by tick every solver solves
    both axes in turn (the first tick, the set-ups, outside the statistics)."""
    names = list(sv["sagittal"])
    n = len(rec["sagittal"])
    out = {name: {ax: np.empty(n - 1) for ax in rec} for name in names}
    for k in range(n):
        for name in names:
            for ax in rec:
                x0, ref = rec[ax][k]
                t0 = time.perf_counter()
                sv[ax][name](x0, ref)
                if k:
                    out[name][ax][k - 1] = time.perf_counter() - t0
    return out


def _row(name: str, one: np.ndarray, both: np.ndarray) -> str:
    o, b = one * 1e3, both * 1e3
    return (
        f"{name:<15}{np.percentile(o, 50):>12.3f}{np.percentile(o, 99):>10.3f}"
        f"{np.percentile(b, 50):>12.3f}{np.percentile(b, 99):>10.3f}"
    )


def _agreement(mc: ModelConfig, cfg: MpcConfig, ticks: list[Tick]) -> tuple[float, float]:
    """Largest difference of DAQP's plan against the active set's (jerks, m/s³) and PIQP's
    (CoM positions, m) over the ticks (sagittal)."""
    ctl, peer = AxisMpc(mc, cfg, "sagittal"), ActiveSetAxisMpc(mc, cfg, "sagittal")
    ref = AxisMpc(mc, cfg, "sagittal", always_qp=True)
    d_peer = d_ref = 0.0
    for x0, zr in ticks:
        a = ctl.solve(x0, zr)
        d_peer = max(d_peer, float(np.abs(a.u - peer.solve(x0, zr).u).max()))
        d_ref = max(d_ref, float(np.abs(a.X[:, [0, 3]] - ref.solve(x0, zr).X[:, [0, 3]]).max()))
    return d_peer, d_ref


def _bench_solve_alone(mc: ModelConfig, cfg: MpcConfig, ticks: list[Tick]) -> None:
    """The constrained solve alone (rows of the closed form in, correction out), DAQP and
    the active set taking turns on the sagittal ticks where a bound binds, µs."""
    ctl, peer = AxisMpc(mc, cfg, "sagittal"), ActiveSetAxisMpc(mc, cfg, "sagittal")
    times: dict[str, list[float]] = {"daqp": [], "active_set": []}
    for x0, zr in ticks:
        for name, mpc in (("daqp", ctl), ("active_set", peer)):
            d = mpc._rows(mpc._closed_form(x0, zr)[1], None)
            if mpc._feasible(d):
                continue
            t0 = time.perf_counter()
            mpc._constrained(d, mpc._lo, mpc._hi)
            times[name].append(time.perf_counter() - t0)
    if not times["daqp"]:
        return
    p = {k: np.percentile(np.array(v) * 1e6, [50, 99]) for k, v in times.items()}
    print(
        f"constrained solve alone ({len(times['daqp'])} binding ticks, sagittal): daqp p50 "
        f"{p['daqp'][0]:.1f} us p99 {p['daqp'][1]:.1f} us; active_set p50 "
        f"{p['active_set'][0]:.1f} us p99 {p['active_set'][1]:.1f} us; ratio p50 "
        f"{p['active_set'][0] / p['daqp'][0]:.2f}"
    )


def _bench_slip(mc: ModelConfig, cfg: MpcConfig) -> None:
    """The slip's ticks on the controller's path, DAQP and the active set: paths, times."""
    ticks = slip_ticks(mc, cfg, 60)
    for name, mpc in (
        ("daqp", AxisMpc(mc, cfg, "sagittal")),
        ("active_set", ActiveSetAxisMpc(mc, cfg, "sagittal")),
    ):
        times, paths = np.empty(len(ticks)), {"unconstrained": 0, "constrained": 0}
        for i, (x0, ref) in enumerate(ticks):
            t0 = time.perf_counter()
            sol = mpc.solve(x0, ref)
            times[i] = time.perf_counter() - t0
            paths["unconstrained" if sol.status == "solved_unconstrained" else "constrained"] += 1
        print(
            f"slip (60 ticks, sagittal) {name:<11} p50 {np.percentile(times, 50) * 1e3:.3f} ms "
            f"p99 {np.percentile(times, 99) * 1e3:.3f} ms; {paths}; PIQP fallbacks "
            f"{mpc.fallbacks} {dict(mpc.fallback_reasons)}"
        )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.bench_mpc", description=__doc__)
    p.add_argument("--quick", action="store_true", help="120 constrained ticks (CI smoke run)")
    a = p.parse_args(argv)
    window = QUICK if a.quick else slice(0, 360)
    mc, cfg = ModelConfig(), MpcConfig()
    rec = {ax: record_ticks(mc, cfg, ax, window.stop)[window] for ax in ("sagittal", "lateral")}
    sv = {ax: solvers(mc, cfg, ax) for ax in rec}
    t = time_interleaved(sv, rec)
    binds = np.array(
        [AxisMpc(mc, cfg, "sagittal").solve(x0, r).status == "solved" for x0, r in rec["sagittal"]]
    )[1:]
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    print(f"{machine_summary()}; load average {load} (1, 5, 15 min)")
    q = AxisQp(AxisMpc(mc, cfg, "sagittal").model, cfg)
    print(
        f"problem: N = {q.N} (N·T = {cfg.horizon_s} s at {1 / mc.T:.0f} Hz), "
        f"{q._P.shape[0]} variables ({q.n_rows} slacks), {q._A.shape[0]} equalities, "
        f"{q._G.shape[0]} inequality rows per axis; condensed: {2 * q.N} jerks, "
        f"{q.n_rows} rows; ticks {window.start}-{window.stop - 1}, "
        f"{int(binds.sum())} of {binds.size} timed with a binding bound (sagittal)"
    )
    print(f"{'solver':<15}{'1 axis p50':>12}{'p99':>10}{'2 axes p50':>12}{'p99':>10}  ms")
    both = {name: r["sagittal"] + r["lateral"] for name, r in t.items()}
    for name, r in t.items():
        print(_row(name, r["sagittal"], both[name]))
    if binds.any() and not binds.all():
        print("ticks with a binding bound only:")
        for name in ("daqp", "active_set", "osqp"):
            print(_row(name, t[name]["sagittal"][binds], both[name][binds]))

    def pct(name: str, q: float) -> float:
        return float(np.percentile(both[name][binds] if binds.any() else both[name], q))

    for peer in ("active_set", "osqp", "piqp"):
        p50, p99 = pct(peer, 50) / pct("daqp", 50), pct(peer, 99) / pct("daqp", 99)
        print(f"ratio {peer}/daqp (both axes, binding ticks): p50 {p50:.2f}  p99 {p99:.2f}")
    d_peer, d_ref = _agreement(mc, cfg, rec["sagittal"])
    print(
        f"daqp plan against active_set: max |du| {d_peer:.1e} m/s³; "
        f"against piqp: max |CoM| {d_ref:.1e} m"
    )
    _bench_solve_alone(mc, cfg, rec["sagittal"])
    ctl = AxisMpc(mc, cfg, "sagittal")
    paths: dict[str, int] = {}
    for x0, ref in rec["sagittal"]:
        st = ctl.solve(x0, ref).status
        paths[st] = paths.get(st, 0) + 1
    print(f"controller paths (sagittal): {paths}; PIQP fallbacks {ctl.fallbacks}")
    _bench_slip(mc, cfg)
    # mass update cost: a new model (gains, QP values, DAQP set-up) vs a cached one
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
