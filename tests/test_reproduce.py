"""Section 8.1 / Fig. 5 reproductions on the linear model (reproduction.figures)."""

import json

import numpy as np
import pytest

from reproduction.figures import main, run


def test_fig9_symmetric_steps_track_zmp_and_keep_torso_distance():
    out, _ = run("fig9")
    # preview tracking error of a smoothstep transfer with R/Q = 1e-6: a few mm (< 5 mm,
    # i.e. well inside the 16 cm foot)
    assert max(out["zmp_tracking_error_m"]) < 0.005
    assert out["torso_displacement_m"] < 1e-9  # symmetric: distance constant to rounding


def test_fig10_longer_steps_move_torsos_apart_by_centimetres():
    out, _ = run("fig10")
    # paper: about 8 cm; the derived model's static gain 2 cm / (1 − 2a) = 5.9 cm (see
    # docs/paper-reproduction.md). Accept 4-9 cm: the same phenomenon, several times 2 cm.
    assert 0.04 < out["torso_displacement_m"] < 0.09
    assert max(out["zmp_tracking_error_m"]) < 0.005  # still tracks the reference


def test_fig11_relative_torso_weight_trades_displacement_for_tracking():
    out, _ = run("fig11")
    # Q_d = 1e-3 must reduce the displacement (paper: 3 cm; derived model: 0.7 cm) and cost
    # ZMP tracking (paper: 4 mm per robot; here the total error stays below 5 mm)
    assert out["torso_displacement_reduction_m"] > 0.005
    assert all(e > 0.0005 for e in out["added_zmp_tracking_error_m"])
    assert max(out["zmp_tracking_error_m"]) < 0.005


def test_fig13_14_reference_offset_removes_the_backward_torso_motion():
    f13, _ = run("fig13")
    f14, _ = run("fig14")
    # Fig. 13: the torsos first close in (mm) and robot 2 is pulled back towards its old
    # feet (cm); the offset of Fig. 14 removes both (to 1 µm)
    assert f13["torso_closing_after_slip_m"] > 0.002
    assert f14["torso_closing_after_slip_m"] < 1e-6
    assert f13["com_deviation_min_m"][1] < -0.005
    assert f14["com_deviation_min_m"][1] > -1e-6
    assert f14["zmp_tracking_error_m"][1] < f13["zmp_tracking_error_m"][1]


def test_fig5_poles_and_heavier_load_damping():
    out, sweeps = run("fig5")
    light, heavy = sweeps
    # the critical region sits at 55-80 N/m, where (1 − 2a) of the difference mode
    # crosses zero (K_eq = M g / 2 z_c = 79.4 N/m)
    assert 55.0 <= out["m0_1kg_k_eq_at_max_modulus_N_per_m"] <= 80.0
    # everywhere else the dominant pole is inside the unit circle
    outside = light.k_eq[light.modulus > 1.0 + 1e-9]
    assert np.all((outside >= 50.0) & (outside <= 80.0))
    assert np.all(light.modulus[light.k_eq >= 85.0] < 1.0)
    # heavier load: smaller pole angle and modulus at high K_eq (less oscillation)
    hi = light.k_eq >= 200.0
    assert np.all(np.abs(np.angle(heavy.dominant[hi])) < np.abs(np.angle(light.dominant[hi])))
    assert np.all(heavy.modulus[hi] < light.modulus[hi])


@pytest.mark.parametrize("fig", ["fig9", "fig5"])
def test_reproduce_cli_prints_json_and_writes_plot(fig, tmp_path, capsys):
    out = tmp_path / f"{fig}.png"
    assert main([fig, "--json", "--plot", str(out)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["figure"] == fig
    assert out.stat().st_size > 10_000
