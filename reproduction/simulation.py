"""Closed-loop simulation of the linear coupled model with the MPC (section 8.1).

Like the paper's validation, the plant *is* the model of eq. 11 on the sagittal axis; the
MPC solves eq. 17/19 every tick from the plant state. Footsteps are straight-line paces
along the carrying axis (both robots move towards +x: robot 1 forward, robot 2 backward).
The paper leaves step length, timing and the initial stance unstated; they come from
:class:`WalkSpec` (defaults: GaitConfig's step length and duration).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from common.arrays import Array
from common.config import GaitConfig, ModelConfig, MpcConfig
from common.messages import Footstep
from services.central_mpc.axis_mpc import AxisMpc
from services.central_mpc.zmp_reference import (
    ReferenceOffset,
    zmp_reference,
    zmp_reference_at,
)


@dataclass(frozen=True)
class WalkSpec:
    """A straight pace along the carrying axis."""

    steps: int = 6
    """Number of steps that move a foot forward (plus a closing step)."""
    step_length: float = GaitConfig().step_length_max
    """Distance between consecutive footsteps, m."""
    step_duration: float = GaitConfig().step_duration
    """s."""
    double_support_ratio: float = GaitConfig().double_support_ratio
    start_delay: float = 0.6
    """Standing still before the first step, s."""
    extra: dict[int, float] = field(default_factory=dict)
    """Extra length of step j (1-based), m: Fig. 10 gives robot 2 two steps 1 cm longer."""
    foot_separation: float = GaitConfig().foot_separation


def pace_footsteps(x0: float, spec: WalkSpec, t_end: float) -> list[Footstep]:
    """Footsteps of one robot along +x from feet at x0, m (y = ±separation/2, yaw 0)."""
    Ts, Td = spec.step_duration, spec.step_duration * spec.double_support_ratio
    t0 = spec.start_delay
    xs = [x0, x0]
    for j in range(1, spec.steps + 1):
        xs.append(xs[-1] + spec.step_length + spec.extra.get(j, 0.0))
    xs.append(xs[-1])  # closing step: feet side by side
    n = len(xs)
    lands = [0.0, 0.0] + [t0 + (j - 1) * Ts - Td for j in range(2, n)]
    lifts = [t0] + [lands[j + 1] + Td for j in range(1, n - 1)] + [t_end + 10.0]
    lifts[-2] = t_end + 10.0  # both final feet stay
    half = 0.5 * spec.foot_separation
    return [
        Footstep(
            x=xs[j],
            y=half if j % 2 else -half,
            yaw=0.0,
            side="left" if j % 2 else "right",
            t_start=lands[j],
            t_end=lifts[j],
        )
        for j in range(n)
    ]


def shifted(steps: Sequence[Footstep], dx: float, after: float) -> list[Footstep]:
    """Steps starting after ``after`` moved by dx along x (re-planned after a slip)."""
    return [
        Footstep(x=s.x + dx, y=s.y, yaw=s.yaw, side=s.side, t_start=s.t_start, t_end=s.t_end)
        if s.t_start > after
        else s
        for s in steps
    ]


@dataclass(frozen=True)
class SimResult:
    """Time series of one run, sagittal axis, robot 1 then robot 2 in the last index."""

    t: Array
    """(K,) s."""
    com: Array
    """K×2 CoM, m."""
    zmp: Array
    """K×2 ZMP (eq. 2 of the model state), m."""
    zmp_ref: Array
    """K×2 reference used at each tick (first horizon sample), m."""
    delta_xc: Array
    """(K,) Δx_c, m."""
    statuses: tuple[str, ...]
    solve_times: Array
    """(K,) s."""


def simulate(
    model_cfg: ModelConfig,
    mpc_cfg: MpcConfig,
    spec1: WalkSpec,
    spec2: WalkSpec,
    duration: float,
    *,
    slip: tuple[float, float] | None = None,
    always_qp: bool = False,
    printed_eq14: bool = False,
) -> SimResult:
    """Run the closed loop for ``duration`` s. ``slip=(t, dx)`` adds dx (m) to robot 2's CoM
    and feet at time t (section 8.1.2): its re-planned steps (those starting after the
    preview window) are shifted; with ``mpc_cfg.reference_offset`` the already-planned
    ones are shifted at once too (Fig. 14)."""
    mpc = AxisMpc(model_cfg, mpc_cfg, "sagittal", always_qp=always_qp, printed_eq14=printed_eq14)
    m, T, N = mpc.model, model_cfg.T, mpc.N
    # start at rest with the ZMP on the feet: x_ci = foot_i − load offset (eq. 10 terms)
    X = np.array([0.0, 0, 0, model_cfg.L, 0, 0])
    feet = [float(f) for f in m.zmp(X)]  # at rest, Δx_c = 0: ZMP = CoM + eq. 10 load terms
    steps = [pace_footsteps(feet[0], spec1, duration), pace_footsteps(feet[1], spec2, duration)]
    offset2 = ReferenceOffset()
    K = round(duration / T)
    out_t, com, zmp, ref0, dxc, st, times = [], [], [], [], [], [], []
    predicted = X.copy()
    for k in range(K):
        t = k * T
        if slip is not None and abs(t - slip[0]) < 0.5 * T:
            X[3] += slip[1]
            steps[1] = shifted(steps[1], slip[1], t + mpc_cfg.horizon_s)
        err = X[3] - predicted[3]  # detected position error of robot 2 (the plant jumped)
        if abs(err) > mpc_cfg.jump_threshold and mpc_cfg.reference_offset:
            offset2.add([err, 0.0], t, mpc_cfg.horizon_s)
        r1 = zmp_reference(steps[0], t, T, N)[:, 0]
        r2 = zmp_reference(offset2.apply(steps[1]), t, T, N)[:, 0]
        ref = np.column_stack([r1, r2])
        sol = mpc.solve(X, ref)
        out_t.append(t)
        com.append(X[[0, 3]].copy())
        zmp.append(m.zmp(X))
        ref0.append(
            np.array(
                [zmp_reference_at(steps[0], t)[0], zmp_reference_at(offset2.apply(steps[1]), t)[0]]
            )
        )
        dxc.append(float(m.delta_xc(X)))
        st.append(sol.status)
        times.append(sol.solve_time_s)
        X = sol.X[1].copy()
        predicted = X.copy()
    return SimResult(
        t=np.array(out_t),
        com=np.array(com),
        zmp=np.array(zmp),
        zmp_ref=np.array(ref0),
        delta_xc=np.array(dxc),
        statuses=tuple(st),
        solve_times=np.array(times),
    )
