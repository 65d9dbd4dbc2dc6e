"""The simulator service's refusals: a message on another robot's key, a command the world
refuses, a fault it cannot apply (one router, no peers)."""

from __future__ import annotations

import math
from collections.abc import Iterator

import msgspec
import pytest

from common import messages as m
from common.bus import BusConfig
from common.config import load_scenario
from common.errors import Rejected
from common.runtime import Service
from services.simulator.service import SimService
from services.simulator.world import make_world
from tests.conftest import BusEnv
from tests.sim_helpers import com_cmd, start_poses


@pytest.fixture
def sim(bus_env: BusEnv) -> Iterator[SimService]:
    config = BusConfig(connect=(bus_env.endpoint,), root=bus_env.root)
    with Service("simulator", load_scenario(), bus_config=config) as svc:
        yield SimService(svc, realtime=False, wait_for_plan=False, viewer=False)


def test_a_command_on_another_robots_key_is_rejected(sim: SimService) -> None:
    cmd = com_cmd(sim.world, 2, 1.0, 1.0, 0.0)
    with pytest.raises(Rejected, match="message for robot 2 on"):
        sim.on_com(sim.svc.keys.com_cmd(1), cmd)
    assert sim._com == {}


def test_a_tick_whose_commands_the_world_refuses_holds_still_and_says_why(
    sim: SimService,
) -> None:
    poses = start_poses(sim.world)
    bad = msgspec.structs.replace(com_cmd(sim.world, 1, *poses[1]), com=[math.nan, 0.0])
    errors = sim.svc.counters["errors"]
    sim._step({1: bad}, {}, {})
    held = make_world(load_scenario())
    held.hold()
    assert sim.svc.counters["errors"] == errors + 1
    assert "non-finite" in sim.svc.last_error
    assert m.encode(sim.world.truth()) == m.encode(held.truth())


def test_a_fault_the_world_cannot_apply_is_rejected_before_it_is_queued(
    sim: SimService,
) -> None:
    with pytest.raises(Rejected, match="slip_max"):
        sim.on_fault(sim.svc.keys.sim_cmd("slip"), m.SlipCmd(robot=1, dx=5.0))
    assert sim._faults.empty()
