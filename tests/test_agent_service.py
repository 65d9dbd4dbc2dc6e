"""The agent service's lockstep input rule (tick k uses its partner's state of tick k − 1)
and its restart on a simulator reset.

A quicker partner may already have published tick k when this agent starts tick k; taking
that one would make a run depend on process timing. These tests drive a real
:class:`AgentService` (a real session on a real router) through its input handlers.
"""

from __future__ import annotations

from collections.abc import Iterator

import msgspec
import pytest

from common import messages as m
from common.bus import BusConfig
from common.config import load_scenario
from common.errors import Rejected
from common.runtime import Service
from services.robot_agent.service import AgentService
from services.simulator.sim import SimWorld
from tests.conftest import BusEnv
from tests.samples import sample


@pytest.fixture
def agent(bus_env: BusEnv) -> Iterator[AgentService]:
    config = BusConfig(connect=(bus_env.endpoint,), root=bus_env.root)
    with Service("robot_agent.1", load_scenario(), bus_config=config) as svc:
        service = AgentService(svc, 1)
        service.on_partner_alive("alive/robot_agent.2", True)
        yield service


def _partner_state(tick: int) -> m.RobotState:
    state = sample(m.RobotState)
    header = m.Header(stamp=tick / 60, tick=tick, sender="robot_agent.2", seq=tick)
    return msgspec.structs.replace(state, header=header, robot=2)


def _deliver(agent: AgentService, *ticks: int) -> None:
    for tick in ticks:
        agent.on_partner("robot/2/state", _partner_state(tick))


def test_lockstep_tick_uses_the_partner_state_of_the_previous_tick_not_a_later_one(
    agent: AgentService,
) -> None:
    _deliver(agent, 3, 4, 5)  # the partner already finished tick 5
    assert agent._partner_ready(5)
    used = agent._partner_for(5)
    assert used is not None and used.header.tick == 4


def test_lockstep_tick_waits_while_the_previous_partner_state_is_missing(
    agent: AgentService,
) -> None:
    _deliver(agent, 3, 4)
    assert not agent._partner_ready(6)  # tick 5 not in yet


def test_the_first_tick_uses_no_partner_state(agent: AgentService) -> None:
    _deliver(agent, 0)  # the partner's tick 0 is in before ours
    assert agent._partner_ready(0)
    assert agent._partner_for(0) is None


def test_a_partner_reset_forgets_its_states_of_the_earlier_run(agent: AgentService) -> None:
    _deliver(agent, 40, 41, 0)  # the simulator was reset: the partner's ticks start again
    assert not agent._partner_ready(2)  # its tick 41 does not stand in for the new tick 1
    used = agent._partner_for(1)
    assert used is not None and used.header.tick == 0


def test_real_time_uses_the_partner_latest_state(agent: AgentService) -> None:
    agent.on_clock("sim/clock", msgspec.structs.replace(sample(m.Clock), mode="realtime"))
    _deliver(agent, 3, 4, 5)
    assert agent._partner_ready(5)
    used = agent._partner_for(5)
    assert used is not None and used.header.tick == 5


def test_a_user_stop_still_holds_after_a_simulator_reset(agent: AgentService) -> None:
    agent.agent.stop("stop command: hold")
    before = agent.agent
    agent.restart_agent(0)
    assert agent.agent is not before  # the new run starts from a fresh agent
    world = SimWorld(load_scenario())
    reading = world.sensors(1)
    assert reading is not None
    out = agent.agent.step(reading, None)
    assert out.state.stop_requested == "stop command: hold"  # the pair keeps holding
    agent.agent.resume()
    assert agent.agent.step(world.sensors(1), None).state.stop_requested == ""


def test_the_mpc_gone_after_it_was_up_stops_the_pair_also_across_a_simulator_reset(
    agent: AgentService,
) -> None:
    agent.on_mpc_alive("alive/central_mpc", False)  # not up yet: the start, nothing to stop
    world = SimWorld(load_scenario())
    assert agent.agent.step(world.sensors(1), None).state.stop_requested == ""
    agent.on_mpc_alive("alive/central_mpc", True)
    agent.on_mpc_alive("alive/central_mpc", False)
    agent.restart_agent(0)
    assert agent.agent.step(world.sensors(1), None).state.stop_requested == "central MPC gone"
    agent.on_mpc_alive("alive/central_mpc", True)
    assert agent.agent.step(world.sensors(1), None).state.stop_requested == ""


def test_a_state_of_another_robot_on_the_partners_key_is_rejected(agent: AgentService) -> None:
    state = msgspec.structs.replace(_partner_state(3), robot=1)
    with pytest.raises(Rejected, match="state of robot 1"):
        agent.on_partner("robot/2/state", state)
    assert agent._partner_for(4) is None
