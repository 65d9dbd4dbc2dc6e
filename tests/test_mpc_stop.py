"""A hold brings a moving CoM to rest along a critically damped stop (central_mpc/stop.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from common.config import ModelConfig, MpcConfig
from services.central_mpc.controller import CentralMpc
from services.central_mpc.stop import stop_step
from tests.test_mpc_supervisor import _standing, _supervisor, _tick

T = 1.0 / 60.0


def _stop(vel: float, acc: float, rate: float, ticks: int) -> np.ndarray:
    """(pos, vel, acc) per tick along one axis, from the origin."""
    state = (np.zeros(1), np.array([vel]), np.array([acc]))
    out = []
    for _ in range(ticks):
        state = stop_step(*state, rate, T)
        out.append([float(x[0]) for x in state])
    return np.array(out)


def test_the_stop_comes_to_rest_where_the_closed_form_says() -> None:
    v0, a0, rate = 0.2, 0.9, 8.0
    path = _stop(v0, a0, rate, 240)
    assert abs(path[-1, 1]) < 1e-6 and abs(path[-1, 2]) < 1e-5
    assert math.isclose(path[-1, 0], 2 * v0 / rate + a0 / rate**2, rel_tol=1e-6)


def test_two_steps_of_a_tick_are_one_step_of_two_ticks() -> None:
    """Exact, not an integration scheme: the stop does not depend on the tick it runs at."""
    state = (np.array([0.1, -0.2]), np.array([0.2, -0.05]), np.array([0.9, 0.3]))
    twice = stop_step(*stop_step(*state, 8.0, T), 8.0, T)
    once = stop_step(*state, 8.0, 2 * T)
    for a, b in zip(twice, once, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)


def test_the_deceleration_stays_near_rate_times_speed_over_e() -> None:
    """An instant stop braked a 0.2 m/s CoM at about 6 m/s² (the base's PD in one tick)."""
    v0, rate = 0.2, 8.0
    peak = -_stop(v0, 0.0, rate, 240)[:, 2].min()
    assert math.isclose(peak, rate * v0 / math.e, rel_tol=0.05)
    assert peak < 0.7


def test_a_hold_called_every_tick_decelerates_the_mpc_state_smoothly() -> None:
    mc = ModelConfig()
    ctl = CentralMpc(mc, MpcConfig())
    ctl.start_from_references([[0.0, 0.0], [mc.L, 0.0]], [[0.0, 0.0], [mc.L, 0.0]])
    for s in ctl._state or []:
        s.vel = np.array([0.2, 0.0])
    accs, vels = [0.0], []  # the state's acceleration before the hold
    for _ in range(120):
        cmds = ctl.hold()
        assert all(c.safe_stop for c in cmds)
        accs.append(cmds[0].com_acc[0])
        vels.append(cmds[0].com_vel[0])
    # No jump: the jerk is at most λ²·v₀ = 12.8 m/s³, 0.21 m/s² per tick (an instant stop
    # asked the base for 0.2 m/s in one tick: 12 m/s²).
    assert np.max(np.abs(np.diff(accs))) <= 1.01 * 8.0**2 * 0.2 * T
    assert abs(vels[-1]) < 1e-3
    assert math.isclose(cmds[1].com[0] - cmds[0].com[0], mc.L, abs_tol=1e-9)  # the pair's span


@pytest.mark.parametrize("kind", ["user", "liveliness", "stale", "solver"])
def test_every_kind_of_supervisor_hold_brakes_a_walking_pair_along_the_stop(kind: str) -> None:
    """The policy's holds (services/central_mpc/supervisor.py) all brake the MPC's state
    along the critically damped stop: no acceleration jump, the CoMs at rest."""
    sup = _supervisor()
    _tick(sup, 5, _standing(4))
    stale_since = 5 - sup.mpc.cfg.stale_ticks - 1  # robot 2 silent since: too old at tick 6
    assert sup.mpc._state is not None
    for s in sup.mpc._state:
        s.vel = np.array([0.2, 0.0])
        s.acc = np.zeros(2)
    accs, vels = [0.0], []
    for tick in range(6, 126):
        states = _standing(tick - 1, stop="stop command: test" if kind == "user" else "")
        if kind == "stale":
            states[2] = _standing(stale_since)[2]
        if kind == "solver":
            out = sup.fail(tick / 60, states, RuntimeError("test"))
        else:
            out = _tick(sup, tick, states, alive={1: True, 2: kind != "liveliness"})
        assert out.mode == "hold" and out.commands is not None, (tick, out.mode)
        assert all(c.safe_stop for c in out.commands)
        accs.append(out.commands[0].com_acc[0])
        vels.append(out.commands[0].com_vel[0])
    rate = sup.mpc.cfg.stop_rate
    assert np.max(np.abs(np.diff(accs))) <= 1.01 * rate**2 * 0.2 * T, kind
    assert -min(accs) < 0.7 and abs(vels[-1]) < 1e-3, kind
