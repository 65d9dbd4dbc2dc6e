"""The G1 humanoid world: chosen by the scenario, it stands under its servos with the centre
of pressure on its feet, and reports a fall when the servos let go."""

from __future__ import annotations

import pytest

from common.config import Scenario, scenario_from_dict
from common.g1 import source
from services.simulator.contact_cop import centre_of_pressure
from services.simulator.sim import SimWorld
from services.simulator.world import make_world
from services.simulator.zmp import polygon_margin

G1 = {"robot": {"model": "g1"}, "model": {"T": 0.01, "L": 1.0}, "sim": {"physics_dt": 0.002}}


def _g1_world():
    try:
        source.description_dir()
    except source.G1Unavailable as exc:  # the guard only: run.py installs the g1 extra
        pytest.skip(str(exc))
    from services.simulator.humanoid_world import HumanoidWorld

    world = make_world(scenario_from_dict(G1))
    assert isinstance(world, HumanoidWorld)
    return world


def test_the_centre_of_pressure_is_the_force_weighted_mean_of_the_contact_points():
    assert centre_of_pressure([(0.0, 0.0), (1.0, 2.0)], [30.0, 10.0]) == (0.25, 0.5)
    assert centre_of_pressure([(0.0, 0.0)], [0.0]) is None


def test_the_cart_table_stays_the_default_world():
    assert Scenario().robot.model == "cart_table"
    assert isinstance(make_world(Scenario()), SimWorld)


def test_a_g1_stands_5_s_under_its_servos_with_the_cop_inside_its_feet():
    world = _g1_world()
    start = world.truth().robots[0].com
    for _ in range(round(5.0 / world.T)):
        world.step()
        truth = world.truth()
        for robot in truth.robots:
            assert not robot.fallen
            assert robot.zmp_in_support
            assert polygon_margin(robot.zmp, robot.support_polygon) > 0.03  # m, mid-feet
    for before, after in zip(start, truth.robots[0].com, strict=True):
        assert after == pytest.approx(before, abs=0.005)
    sensors = world.sensors(1)
    assert sensors is not None and len(sensors.joint_positions) == 29
    weight = 33.34 * 9.81
    assert sum(sensors.foot_forces.values()) == pytest.approx(weight, rel=0.02)


def test_a_g1_whose_servos_are_off_falls_and_the_truth_says_so():
    world = _g1_world()
    world.set_servos(1, on=False)
    for _ in range(round(2.0 / world.T)):
        world.step()
    truth = world.truth()
    assert truth.robots[0].fallen
    assert not truth.robots[1].fallen
