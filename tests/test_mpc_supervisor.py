"""The central MPC's safety policy (services/central_mpc/supervisor.py), without a router.

A real :class:`CentralMpc` under a real :class:`Supervisor`, fed the states an MPC reads
(of the tick before: a robot's state of tick k − 1 is on time at tick k).
"""

from __future__ import annotations

import msgspec
import numpy as np
import pytest

from common import messages as m
from common.config import MpcConfig, load_scenario
from services.central_mpc.controller import CentralMpc
from services.central_mpc.supervisor import SafeStop, Supervisor, TickControl
from tests.samples import sample

SCENARIO = load_scenario()
L = SCENARIO.model.L
ALIVE = {1: True, 2: True}


def _supervisor(mpc_cfg: MpcConfig | None = None) -> Supervisor:
    s = SCENARIO
    return Supervisor(CentralMpc(s.model, mpc_cfg or s.mpc, s.gait))


def _header(tick: int, sender: str) -> m.Header:
    return m.Header(stamp=tick / 60, tick=tick, sender=sender, seq=tick)


def _standing(tick: int, com2_shift: float = 0.0, stop: str = "") -> dict[int, m.RobotState]:
    """Both robots' states of tick ``tick``, standing L apart along x (robot 2's reading
    shifted by ``com2_shift``, m), their bases holding no CoM reference yet (a run's start);
    robot 2's asks for a user stop ``stop``."""
    states = {}
    for robot, x in ((1, 0.0), (2, L + com2_shift)):
        state = msgspec.structs.replace(
            sample(m.RobotState), header=_header(tick, f"robot_agent.{robot}"), robot=robot
        )
        states[robot] = msgspec.structs.replace(
            state,
            com=[x, 0.0, 0.0],
            com_vel=[0.0, 0.0],
            stop_requested=stop if robot == 2 else "",
            com_reference=None,
            object_pose=None,  # no measurement through the table: the separation stays
        )
    return states


def _footsteps() -> dict[int, list[m.Footstep]]:
    """Each robot's two feet under it (see :func:`_standing`), for the next 100 s."""
    return {
        robot: [
            m.Footstep(x=x, y=y, yaw=0.0, side=side, t_start=0.0, t_end=100.0)
            for side, y in (("left", 0.1), ("right", -0.1))
        ]
        for robot, x in ((1, 0.0), (2, L))
    }


def _tick(sup: Supervisor, tick: int, states: dict[int, m.RobotState], **kw) -> TickControl:
    footsteps = kw.pop("footsteps", _footsteps())
    return sup.tick(tick / 60, tick, states, footsteps, kw.pop("alive", ALIVE))


def _silent(robot: int, since: int, tick: int) -> dict[int, m.RobotState]:
    """The states tick ``tick`` reads when robot ``robot``'s newest is of tick ``since``."""
    states = _standing(tick - 1)
    states[robot] = _standing(since)[robot]
    return states


def _held(out: TickControl) -> bool:
    return out.commands is not None and all(c.safe_stop for c in out.commands)


@pytest.mark.parametrize("robot", [1, 2])
def test_a_robot_silent_for_more_than_stale_ticks_holds_with_it_as_the_culprit(
    robot: int,
) -> None:
    sup = _supervisor()
    stale = SCENARIO.mpc.stale_ticks
    assert _tick(sup, 5, _standing(4)).mode == "walk"
    last = 5  # the robot's newest state is of tick 5 from now on
    for tick in range(6, last + 2 + stale):  # silent for 0 … stale ticks: still on time
        out = _tick(sup, tick, _silent(robot, last, tick))
        assert out.mode == "walk", tick
    tick = last + 2 + stale
    out = _tick(sup, tick, _silent(robot, last, tick))
    assert out.mode == "hold" and _held(out)
    assert out.stop == SafeStop("stale", robot, f"robot {robot} silent for {stale + 1} ticks")
    assert out.report == out.stop


def test_an_agent_whose_liveliness_is_lost_holds_with_it_as_the_culprit() -> None:
    sup = _supervisor()
    _tick(sup, 5, _standing(4))
    out = _tick(sup, 6, _standing(5), alive={1: True, 2: False})
    assert out.mode == "hold" and _held(out)
    assert (out.stop.kind, out.stop.robot) == ("liveliness", 2)  # type: ignore[union-attr]


def test_no_state_from_a_robot_holds_nothing_until_a_reading_then_latches_it() -> None:
    sup = _supervisor()
    only_1 = {1: _standing(0)[1]}
    out = _tick(sup, 0, only_1)
    assert out.mode == "hold" and out.commands is None and out.report is None
    assert (out.stop.kind, out.stop.robot) == ("no_state", 2)  # type: ignore[union-attr]


def test_a_user_stop_holds_without_error_and_resumes_from_the_held_point() -> None:
    """Each robot's odometry drifts its own way while walking (cm per minute): the resume
    continues from where the pair was held, not from the readings."""
    sup = _supervisor()
    _tick(sup, 5, _standing(4))
    out = _tick(sup, 6, _standing(5, stop="stop command: test"))
    assert out.mode == "hold" and _held(out)
    assert out.stop == SafeStop("user", None, "stop command: test")
    held = [c.com.copy() for c in out.commands]  # type: ignore[union-attr]
    drift = 0.008  # below mpc.jump_threshold: odometry drift, not a slip
    for tick in (7, 8):
        out = _tick(sup, tick, _standing(tick - 1, drift, stop="stop command: test"))
        assert out.report is None  # one report per episode
        np.testing.assert_allclose([c.com for c in out.commands], held, atol=5e-4)
    out = _tick(sup, 9, _standing(8, drift))
    assert out.mode == "walk" and out.resumed is not None and out.resumed.kind == "user"
    for cmd, point in zip(out.commands, held, strict=True):  # type: ignore[arg-type]
        assert not cmd.safe_stop
        assert np.linalg.norm(cmd.com - point) < 1e-3, (cmd.com, point)


def test_a_resume_after_a_stale_robot_continues_from_where_the_pair_was_held() -> None:
    sup = _supervisor()
    _tick(sup, 5, _standing(4))
    out = _tick(sup, 10, _silent(2, 1, 10))
    assert out.stop is not None and out.stop.kind == "stale"
    held = [c.com.copy() for c in out.commands]  # type: ignore[union-attr]
    drift = 0.008
    for tick in (11, 12):
        out = _tick(sup, tick, {1: _standing(tick - 1)[1], 2: _standing(1, drift)[2]})
        assert out.report is None  # one report per episode, though the count goes up
        np.testing.assert_allclose([c.com for c in out.commands], held, atol=5e-4)
    out = _tick(sup, 13, _standing(12, drift))
    assert out.mode == "walk" and out.resumed is not None and out.resumed.kind == "stale"
    for cmd, point in zip(out.commands, held, strict=True):  # type: ignore[arg-type]
        assert np.linalg.norm(cmd.com - point) < 1e-3, (cmd.com, point)


def test_without_both_robots_footsteps_the_pair_stands_even_when_a_stop_is_asked() -> None:
    sup = _supervisor()
    for footsteps in ({1: [], 2: []}, {1: _footsteps()[1], 2: []}):
        out = _tick(sup, 5, _standing(4, stop="stop command: test"), footsteps=footsteps)
        assert out.mode == "stand" and out.plan is None and out.stop is None
        assert out.commands is not None and not any(c.safe_stop for c in out.commands)


def test_a_failed_solve_holds_with_kind_solver_and_no_culprit_robot() -> None:
    sup = _supervisor(MpcConfig(e_minus=0.05, e_plus=-0.05))  # no Δx_c satisfies eq. 20
    out = _tick(sup, 5, _standing(4))
    assert out.mode == "hold" and _held(out) and out.plan is None
    assert out.stop == SafeStop("solver", None, "solver failed on tick 5: INVALID_BOUNDS")
    assert out.report == out.stop
    assert _tick(sup, 6, _standing(5)).report is None  # the same episode


def test_a_new_kind_of_stop_is_reported_and_each_episode_once() -> None:
    sup = _supervisor()
    _tick(sup, 5, _standing(4))
    reports = []
    for tick in range(6, 16):
        if tick < 10:
            states = _standing(tick - 1, stop="stop command: test")  # a user stop
        elif tick < 13:
            states = _silent(1, 4, tick)  # and then robot 1 silent
        else:
            states = _standing(tick - 1)  # back
        out = _tick(sup, tick, states)
        reports += [] if out.report is None else [(tick, out.report.kind, out.report.robot)]
    assert reports == [(6, "user", None), (10, "stale", 1)]
    assert _tick(sup, 16, _silent(1, 4, 16)).report is not None  # a new episode after a walk


def test_a_fresh_controller_takes_over_the_references_the_robots_hold_not_the_odometry() -> None:
    """As a restarted MPC process: after a minute of walking each robot's odometry has
    drifted ≈ 2.5 cm its own way from the references its base holds (the last commands of
    the MPC before)."""
    sup = _supervisor()
    held = {1: [0.0, 0.0], 2: [L, 0.0]}
    drift = {1: 0.025, 2: -0.02}
    for tick in (5, 6, 7):
        states = _standing(tick - 1)
        for robot, state in states.items():
            reading = [held[robot][0] + drift[robot], 0.0, 0.0]
            states[robot] = msgspec.structs.replace(state, com=reading, com_reference=held[robot])
        out = _tick(sup, tick, states)
        assert out.took_over == ((held[1], held[2]) if tick == 5 else None)
        for cmd in out.commands:  # type: ignore[union-attr]
            assert np.linalg.norm(cmd.com - held[cmd.robot]) < 1e-3, (cmd.robot, cmd.com)


def test_a_control_error_holds_with_kind_solver() -> None:
    sup = _supervisor()
    _tick(sup, 5, _standing(4))
    out = sup.fail(6 / 60, _standing(5), RuntimeError("boom"))
    assert out.mode == "hold" and _held(out)
    assert out.stop == SafeStop("solver", None, "control failed: RuntimeError('boom')")
