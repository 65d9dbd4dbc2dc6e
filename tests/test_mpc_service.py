"""The MPC service's wiring: its lockstep inputs (tick k solves on the states and footsteps
of k − 1), its reports and its parameter changes.

The MPC runs one tick behind the agents, so its solve overlaps theirs. It must take exactly
tick k − 1 even when a quicker agent's tick-k state is already in, or a run would depend on
process timing. These tests drive a real :class:`MpcService` (a real session on a real
router) through its input handlers; the safety policy it wires is tested without a router
in test_mpc_supervisor.py.
"""

from __future__ import annotations

from collections.abc import Iterator

import msgspec
import numpy as np
import pytest

from common import messages as m
from common.bus import BusConfig
from common.config import load_scenario
from common.errors import Rejected
from common.runtime import Service
from services.central_mpc.service import MpcService
from tests.conftest import BusEnv
from tests.samples import sample


@pytest.fixture
def mpc(bus_env: BusEnv) -> Iterator[MpcService]:
    config = BusConfig(connect=(bus_env.endpoint,), root=bus_env.root)
    with Service("central_mpc", load_scenario(), bus_config=config) as svc:
        service = MpcService(svc)
        for i in (1, 2):
            service.on_alive(f"alive/robot_agent.{i}", True)
        yield service


def _header(tick: int, sender: str = "simulator") -> m.Header:
    return m.Header(stamp=tick / 60, tick=tick, sender=sender, seq=tick)


def _clock(tick: int, mode: str = "lockstep", sensing: tuple[bool, bool] = (True, True)) -> m.Clock:
    return m.Clock(header=_header(tick), mode=mode, sensing=list(sensing))  # type: ignore[arg-type]


def _deliver(mpc: MpcService, robot: int, *ticks: int, footsteps: bool = True) -> None:
    for tick in ticks:
        header = _header(tick, f"robot_agent.{robot}")
        if footsteps:
            steps = msgspec.structs.replace(sample(m.Footsteps), header=header, robot=robot)
            step = msgspec.structs.replace(steps.steps[0], t_start=float(tick))  # marks the tick
            mpc.on_footsteps(
                mpc.svc.keys.footsteps(robot), msgspec.structs.replace(steps, steps=[step])
            )
        state = msgspec.structs.replace(sample(m.RobotState), header=header, robot=robot)
        mpc.on_state(mpc.svc.keys.state(robot), state)


def _handled(mpc: MpcService, tick: int, sensing: tuple[bool, bool] = (True, True)) -> None:
    """As the control loop leaves it after tick ``tick``."""
    mpc.lockstep.handled(tick)
    mpc._sensing_done = list(sensing)


def test_lockstep_tick_solves_on_the_states_of_the_previous_tick_not_a_later_one(
    mpc: MpcService,
) -> None:
    for robot in (1, 2):
        _deliver(mpc, robot, 3, 4, 5)  # both agents already finished tick 5
    _handled(mpc, 4)
    basis, sensing = mpc._basis(_clock(5))
    assert basis == 4 and mpc._ready(basis, sensing)
    states, footsteps = mpc._inputs(basis)
    assert {i: s.header.tick for i, s in states.items()} == {1: 4, 2: 4}
    assert [steps[0].t_start for steps in footsteps.values()] == [4.0, 4.0]


def test_lockstep_tick_waits_while_a_state_of_the_previous_tick_is_missing(
    mpc: MpcService,
) -> None:
    _deliver(mpc, 1, 3, 4)
    _deliver(mpc, 2, 3)
    _handled(mpc, 4)
    basis, sensing = mpc._basis(_clock(5))
    assert not mpc._ready(basis, sensing)  # robot 2's tick 4 not in yet
    _handled(mpc, 4, sensing=(True, False))  # ... but its sensors were not sent at tick 4
    basis, sensing = mpc._basis(_clock(5))
    assert mpc._ready(basis, sensing)
    assert mpc._inputs(basis)[0][2].header.tick == 3  # its newest from before


def test_the_first_tick_solves_on_its_own_states(mpc: MpcService) -> None:
    basis, sensing = mpc._basis(_clock(0))
    assert basis == 0 and not mpc._ready(basis, sensing)
    for robot in (1, 2):
        _deliver(mpc, robot, 0)
    assert mpc._ready(basis, sensing)
    _handled(mpc, 40)  # joining a run mid-way (or after a reset): no k − 1 handled here
    assert mpc._basis(_clock(7))[0] == 7


def test_footsteps_sent_ticks_ago_still_count(mpc: MpcService) -> None:
    for robot in (1, 2):
        _deliver(mpc, robot, 10)  # footsteps go out only when they change
        _deliver(mpc, robot, *range(11, 31), footsteps=False)
    _handled(mpc, 29)
    _, footsteps = mpc._inputs(mpc._basis(_clock(30))[0])
    assert [steps[0].t_start for steps in footsteps.values()] == [10.0, 10.0]


def test_real_time_solves_on_the_latest_states(mpc: MpcService) -> None:
    for robot in (1, 2):
        _deliver(mpc, robot, 3, 4, 5)
    basis, _ = mpc._basis(_clock(5, mode="realtime"))
    assert basis is None
    states, _ = mpc._inputs(basis)
    assert {s.header.tick for s in states.values()} == {5}


def _standing(tick: int, com2_shift: float = 0.0, stop: str = "") -> dict[int, m.RobotState]:
    """Both robots standing L apart along x (robot 2's reading shifted by ``com2_shift``, m),
    their bases holding no CoM reference yet (a run's start)."""
    L = load_scenario().model.L
    states = {}
    for robot, x in ((1, 0.0), (2, L + com2_shift)):
        state = msgspec.structs.replace(
            sample(m.RobotState), header=_header(tick, f"robot_agent.{robot}"), robot=robot
        )
        states[robot] = msgspec.structs.replace(
            state,
            com=[x, 0.0, 0.0],
            com_vel=[0.0, 0.0],
            stop_requested=stop,
            com_reference=None,
            object_pose=None,  # no measurement through the table: the separation stays
        )
    return states


def _standing_footsteps() -> dict[int, list[m.Footstep]]:
    """Each robot's two feet under it (see :func:`_standing`), for the next 100 s."""
    L = load_scenario().model.L
    return {
        robot: [
            m.Footstep(x=x, y=y, yaw=0.0, side=side, t_start=0.0, t_end=100.0)
            for side, y in (("left", 0.1), ("right", -0.1))
        ]
        for robot, x in ((1, 0.0), (2, L))
    }


def test_a_stale_robot_is_reported_once_on_its_state_key_and_a_user_stop_not_at_all(
    mpc: MpcService,
) -> None:
    """The supervisor's policy itself is tested in test_mpc_supervisor.py; here its
    report reaches ``…/error`` on the culprit's key, once per episode."""
    footsteps, alive = _standing_footsteps(), {1: True, 2: True}
    mpc.control(5 / 60, 5, _standing(4), footsteps, alive)
    for tick in (6, 7):
        mpc.control(
            tick / 60, tick, _standing(tick - 1, stop="stop command: test"), footsteps, alive
        )
    assert mpc.svc.counters["errors"] == 0  # a user stop is no error
    for tick in range(10, 15):
        states = _standing(tick - 1)
        states[2] = _standing(4)[2]  # robot 2 silent since tick 4
        out = mpc.control(tick / 60, tick, states, footsteps, alive)
        assert out.stop is not None and out.stop.kind == "stale"
    assert mpc.svc.counters["errors"] == 1
    assert mpc.svc.last_error.startswith(f"{mpc.svc.keys.state(2)}: safe stop: robot 2 silent")
    assert mpc.svc.counters["safe_stop_ticks"] == 7


def _record_published(mpc: MpcService) -> list[tuple]:
    """The commands the service publishes from now on, one tuple per tick (still published)."""
    published: list[tuple] = []
    publish = mpc._put_commands

    def record(stamp: float, tick: int, commands: tuple) -> None:
        published.append(commands)
        publish(stamp, tick, commands)

    mpc._put_commands = record  # type: ignore[method-assign]
    return published


def test_a_parameter_change_mid_walk_continues_from_the_same_state(mpc: MpcService) -> None:
    footsteps, alive = _standing_footsteps(), {1: True, 2: True}
    published = _record_published(mpc)
    mpc.control(5 / 60, 5, _standing(4), footsteps, alive)
    before = [c.com.copy() for c in published[-1]]
    mpc.on_param("mpc.Q_d", 1e-3)
    mpc.apply_parameters()
    mpc.control(6 / 60, 6, _standing(5, 0.008), footsteps, alive)  # readings drifted 8 mm
    for cmd, point in zip(published[-1], before, strict=True):
        assert np.linalg.norm(cmd.com - point) < 1e-3, (cmd.com, point)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # Q_d = 1e308 overflows on purpose
def test_a_controller_that_cannot_be_rebuilt_is_refused_and_the_old_one_runs_on(
    mpc: MpcService,
) -> None:
    footsteps, alive = _standing_footsteps(), {1: True, 2: True}
    mpc.control(5 / 60, 5, _standing(4), footsteps, alive)
    running = mpc.mpc
    unbuildable = msgspec.structs.replace(mpc.svc.scenario.mpc, Q_d=1e308)  # past the schema
    mpc.svc.scenario = msgspec.structs.replace(mpc.svc.scenario, mpc=unbuildable)
    with pytest.raises(Rejected, match=r"mpc\.Q_d: the controller cannot be built"):
        mpc.on_param("mpc.Q_d", 1e308)
    mpc.apply_parameters()
    assert mpc.mpc is running
    out = mpc.control(6 / 60, 6, _standing(5), footsteps, alive)
    assert out.commands is not None


def test_a_state_on_another_robots_key_is_rejected(mpc: MpcService) -> None:
    state = msgspec.structs.replace(sample(m.RobotState), header=_header(3), robot=2)
    with pytest.raises(Rejected, match="state of robot 2"):
        mpc.on_state(mpc.svc.keys.state(1), state)
    assert mpc._states[1].newest() is None and mpc._states[2].newest() is None


def test_ticks_the_daqp_solve_leaves_to_piqp_are_counted_in_the_status(mpc: MpcService) -> None:
    """Robot 2 read 8 cm farther than L (beyond e⁺ = 5 cm): the first ticks' hard problem
    needs multipliers above ρ, so PIQP solves them; the status counts each by its reason."""
    footsteps, alive = _standing_footsteps(), {1: True, 2: True}
    for tick in range(5, 8):
        out = mpc.control(tick / 60, tick, _standing(tick - 1, 0.08), footsteps, alive)
        assert out.commands is not None and out.stop is None
    counted = {k: v for k, v in mpc.svc.counters.items() if k.startswith("solver_fallback.")}
    assert counted == {"solver_fallback.multiplier_above_slack_weight": 3}
    assert mpc.mpc.sagittal.fallbacks == 3
