"""The world interface: make_world picks the world, and the cart-table world provides it."""

import pytest

from common.config import load_scenario
from common.errors import Rejected
from services.simulator.sim import SimWorld
from services.simulator.world import World, make_world

MEMBERS = [name for name in vars(World) if not name.startswith("_")]


def test_the_default_scenario_runs_in_the_cart_table_world():
    scenario = load_scenario()
    world = make_world(scenario)
    assert isinstance(world, SimWorld)
    assert (world.tick, world.time, world.T) == (0, 0.0, scenario.model.T)


def test_the_cart_table_world_has_every_member_of_the_interface():
    assert {"T", "tick", "time", "step", "hold", "sensors", "truth", "apply"} <= set(MEMBERS)
    world = make_world(load_scenario())
    for name in MEMBERS:
        assert hasattr(world, name), name


def test_a_world_advances_one_tick_per_step_and_hold():
    world = make_world(load_scenario())
    world.step()
    world.hold()
    assert world.tick == 2
    assert world.time == 2 * world.T
    assert world.truth().header.tick == 2


def test_the_sensors_of_an_unknown_robot_are_rejected():
    world = make_world(load_scenario())
    with pytest.raises(Rejected, match="robot must be 1 or 2, got 3"):
        world.sensors(3)
