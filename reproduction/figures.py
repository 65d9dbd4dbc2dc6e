"""``tandem reproduce fig5|fig9|fig10|fig11|fig13|fig14 [--json] [--plot OUT.png]``.

Each figure of section 8.1 (and Fig. 5 of section 6.4) as numbers (JSON, every quantity
named with its unit) and a matplotlib drawing. Simulations of the linear model with the
MPC in closed loop, the paper's parameters (ModelConfig/MpcConfig defaults). The paper
does not state the Δx_c bounds of its simulations; its Fig. 10 displacement exceeds the
default ±5 cm, so eq. 20 is off here (``use_delta_bounds=False``).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import msgspec
import numpy as np

from common.config import ModelConfig, MpcConfig
from reproduction.simulation import SimResult, WalkSpec, simulate
from reproduction.stability import sweep_k_eq

FIGURES = ("fig5", "fig9", "fig10", "fig11", "fig13", "fig14")
DURATION_S = 6.0
SLIP_T_S = 2.1
SLIP_M = 0.02
LONGER = {3: 0.01, 4: 0.01}  # robot 2: two footsteps 1 cm longer (Fig. 10)
FIG5_MASSES_KG = (1.0, 3.0)


def _mpc(**kw: Any) -> MpcConfig:
    return msgspec.structs.replace(MpcConfig(), use_delta_bounds=False, **kw)


def _walk_metrics(r: SimResult) -> dict[str, Any]:
    err = np.abs(r.zmp - r.zmp_ref).max(axis=0)
    return {
        "zmp_tracking_error_m": [float(e) for e in err],
        "torso_displacement_m": float(np.abs(r.delta_xc).max()),
        "delta_xc_final_m": float(r.delta_xc[-1]),
        "qp_statuses": sorted(set(r.statuses)),
    }


def run(fig: str, printed_eq14: bool = False) -> tuple[dict[str, Any], Any]:
    """Numbers of one figure and the data to plot."""
    mc = ModelConfig()
    if fig == "fig5":
        ks = np.arange(10.0, 301.0, 5.0)
        sweeps = [sweep_k_eq(mc, MpcConfig(), ks, m0) for m0 in FIG5_MASSES_KG]
        out: dict[str, Any] = {"k_eq_N_per_m": ks.tolist(), "masses_kg": list(FIG5_MASSES_KG)}
        for s in sweeps:
            key = f"m0_{s.m0:g}kg"
            out[f"{key}_dominant_pole_modulus"] = s.modulus.round(6).tolist()
            out[f"{key}_max_modulus"] = float(s.modulus.max())
            out[f"{key}_k_eq_at_max_modulus_N_per_m"] = float(s.k_eq[np.argmax(s.modulus)])
            out[f"{key}_unstable_k_eq_N_per_m"] = s.k_eq[s.modulus > 1.0 + 1e-9].tolist()
            out[f"{key}_pole_angle_at_300_rad"] = float(abs(np.angle(s.dominant[-1])))
        return out, sweeps
    spec = WalkSpec()
    if fig == "fig9":
        r = simulate(mc, _mpc(), spec, spec, DURATION_S, printed_eq14=printed_eq14)
        return _walk_metrics(r), (r, None)
    if fig in ("fig10", "fig11"):
        Q_d = 0.0 if fig == "fig10" else 1e-3
        longer = WalkSpec(extra=LONGER)
        r = simulate(mc, _mpc(Q_d=Q_d), spec, longer, DURATION_S, printed_eq14=printed_eq14)
        out = _walk_metrics(r)
        out["Q_d"] = Q_d
        if fig == "fig11":
            r10 = simulate(mc, _mpc(Q_d=0.0), spec, longer, DURATION_S, printed_eq14=printed_eq14)
            out["torso_displacement_fig10_m"] = float(np.abs(r10.delta_xc).max())
            out["torso_displacement_reduction_m"] = (
                out["torso_displacement_fig10_m"] - out["torso_displacement_m"]
            )
            extra = np.abs(r.zmp - r.zmp_ref).max(axis=0) - np.abs(r10.zmp - r10.zmp_ref).max(
                axis=0
            )
            out["added_zmp_tracking_error_m"] = [float(e) for e in extra]
        return out, (r, None)
    if fig in ("fig13", "fig14"):
        offset = fig == "fig14"
        cfg = _mpc(reference_offset=offset)
        r = simulate(
            mc, cfg, spec, spec, DURATION_S, slip=(SLIP_T_S, SLIP_M), printed_eq14=printed_eq14
        )
        base = simulate(mc, cfg, spec, spec, DURATION_S, printed_eq14=printed_eq14)
        after = r.t >= SLIP_T_S
        # undesirable motion: CoM deviation from the slip-free run (robot 2 shifted by the slip)
        dev = r.com - base.com
        dev[after, 1] -= SLIP_M
        out = {
            "reference_offset": offset,
            "slip_m": SLIP_M,
            "slip_time_s": SLIP_T_S,
            "peak_com_deviation_m": [float(np.abs(dev[after, i]).max()) for i in range(2)],
            "com_deviation_min_m": [float(dev[after, i].min()) for i in range(2)],
            "com_deviation_max_m": [float(dev[after, i].max()) for i in range(2)],
            # Fig. 13's undesirable motion: the torsos first close in after the jump
            "torso_closing_after_slip_m": float(r.delta_xc[after][0] - r.delta_xc[after].min()),
            "min_delta_xc_after_slip_m": float(r.delta_xc[after].min()),
            "max_delta_xc_after_slip_m": float(r.delta_xc[after].max()),
            "zmp_tracking_error_m": [float(e) for e in np.abs(r.zmp - r.zmp_ref).max(axis=0)],
            "qp_statuses": sorted(set(r.statuses)),
        }
        return out, (r, base)
    raise ValueError(f"unknown figure {fig!r}; one of {', '.join(FIGURES)}")


def plot(fig: str, data: Any, path: str) -> None:
    """Draw the figure with matplotlib (Agg) into ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if fig == "fig5":
        f, ax = plt.subplots(1, 2, figsize=(10, 4))
        th = np.linspace(-0.3, 0.3, 200)
        ax[0].plot(np.cos(th), np.sin(th), "k--", lw=0.8, label="unit circle")
        for s in data:
            d = s.dominant
            ax[0].plot(d.real, np.abs(d.imag), ".-", label=f"m0 = {s.m0:g} kg")
            ax[1].plot(s.k_eq, s.modulus, ".-", label=f"m0 = {s.m0:g} kg")
        ax[0].set(xlabel="Re z", ylabel="|Im z|", title="dominant pole, K_eq 10→300 N/m")
        ax[1].axhline(1.0, color="k", lw=0.8)
        ax[1].set(xlabel="K_eq (N/m)", ylabel="|z| dominant")
        for a in ax:
            a.legend()
            a.grid(True)
    else:
        r, _ = data
        f, ax = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
        for i, c in enumerate(("tab:blue", "tab:red")):
            ax[0].plot(r.t, r.zmp_ref[:, i], "--", color=c, lw=0.8, label=f"ZMP ref {i + 1}")
            ax[0].plot(r.t, r.zmp[:, i], color=c, lw=1.0, label=f"ZMP {i + 1}")
            ax[0].plot(r.t, r.com[:, i], ":", color=c, lw=1.5, label=f"CoM {i + 1}")
        ax[0].set(ylabel="x (m)", title=f"{fig}: sagittal ZMP and CoM")
        ax[0].legend(ncol=3, fontsize=7)
        ax[1].plot(r.t, r.com[:, 1] - r.com[:, 0], "k")
        ax[1].set(xlabel="t (s)", ylabel="x_c2 − x_c1 (m)")
        for a in ax:
            a.grid(True)
    f.tight_layout()
    f.savefig(path, dpi=110)
    plt.close(f)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="tandem reproduce", description=__doc__.splitlines()[0])
    p.add_argument("figure", choices=FIGURES)
    p.add_argument("--json", action="store_true", help="print the numbers as JSON only")
    p.add_argument("--plot", metavar="OUT.png", help="draw the figure into this file")
    p.add_argument(
        "--printed-eq14",
        action="store_true",
        help="comparison variant: eq. 14 as printed (M for M̂), not the derived model",
    )
    a = p.parse_args(argv)
    numbers, data = run(a.figure, printed_eq14=a.printed_eq14)
    numbers = {
        "figure": a.figure,
        "model": "printed_eq14" if a.printed_eq14 else "derived",
        **numbers,
    }
    if a.plot:
        plot(a.figure, data, a.plot)
    if a.json:
        print(json.dumps(numbers))
    else:
        print(json.dumps(numbers, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
