"""Ground-truth measurements of a standing pair: loads, the measured ZMP (eq. A.7), support."""

import math

import pytest

from common.geometry import foot_corners
from services.simulator.feet import FootPose
from services.simulator.sim import SimWorld
from services.simulator.zmp import inside_polygon
from tests.sim_helpers import default_world


def _standing() -> SimWorld:
    world = default_world()
    for _ in range(30):
        world.hold()
    return world


@pytest.fixture(scope="module")
def world() -> SimWorld:
    return _standing()


def _feet(world: SimWorld, robot: int) -> dict[str, FootPose]:
    left, right = world.truth().robots[robot - 1].feet
    return {
        "left": FootPose(left[0], left[1], 0.0, left[2], True),
        "right": FootPose(right[0], right[1], 0.0, right[2], True),
    }


def test_the_hands_of_a_standing_pair_carry_the_table_and_payload(world):
    carried = world.truth().carried_mass
    down = sum(world.measure.hand_force(r)[2] for r in (1, 2))
    assert math.isclose(down, -carried * world.g, rel_tol=1e-3)


def test_the_torso_wrench_of_a_standing_robot_is_its_arms_weight_and_hand_load(world):
    ri = world.index.robots[1]
    arms = float(world.model.body_mass[ri.bodies].sum() - world.model.body_mass[ri.torso])
    f_ext, _ = world.measure.torso_wrench(1)
    hand_z = world.measure.hand_force(1)[2]
    assert math.isclose(f_ext[2], -arms * world.g + hand_z, rel_tol=1e-3)


def test_the_normal_force_of_eq_a7_is_what_the_legs_carry(world):
    ri = world.index.robots[1]
    torso = float(world.model.body_mass[ri.torso])
    f_ext, _ = world.measure.torso_wrench(1)
    _, f_n = world.measure.zmp(1)
    assert math.isclose(f_n, -torso * world.g + f_ext[2], rel_tol=1e-3)


def test_the_zmp_is_measured_once_per_state_until_cleared(world):
    first = world.measure.zmp(2)
    assert world.measure.zmp(2) is first
    world.measure.clear()
    again = world.measure.zmp(2)
    assert again is not first and again == first


def test_the_feet_share_the_whole_normal_force_by_the_lever_rule(world):
    _, f_n = world.measure.zmp(1)
    forces = world.measure.foot_forces(1, _feet(world, 1))
    assert math.isclose(forces["left"] + forces["right"], -f_n, rel_tol=1e-12)


def test_a_single_foot_in_contact_carries_the_whole_load(world):
    feet = _feet(world, 1)
    r = feet["right"]
    feet["right"] = FootPose(r.x, r.y, 0.02, r.yaw, False)
    _, f_n = world.measure.zmp(1)
    assert world.measure.foot_forces(1, feet) == {"left": -f_n, "right": 0.0}


def test_the_support_polygon_is_the_hull_of_the_soles_in_contact(world):
    g = world.scenario.gait
    feet = _feet(world, 2)
    size = (g.foot_length, g.foot_width)
    corners = [c for f in feet.values() for c in foot_corners(f.x, f.y, f.yaw, *size)]
    hull = world.measure.support(2, feet)
    assert set(hull) <= set(corners)
    assert all(inside_polygon(c, hull) for c in corners)
    left = feet["left"]
    one = world.measure.support(2, {**feet, "right": FootPose(0.0, 0.0, 0.02, 0.0, False)})
    assert set(one) == set(foot_corners(left.x, left.y, left.yaw, *size))


def test_the_standing_pairs_zmp_is_inside_its_support(world):
    for robot in (1, 2):
        zmp, _ = world.measure.zmp(robot)
        assert inside_polygon(zmp, world.measure.support(robot, _feet(world, robot)))
