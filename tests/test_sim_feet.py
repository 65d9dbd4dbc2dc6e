"""The simulator's feet when footsteps stop coming: an empty list, an agent gone."""

from common.messages import Footstep
from services.simulator.feet import steps_begun
from tests.sim_helpers import com_cmd, default_world, pace_steps, start_poses


def _step(side: str, x: float, t_start: float, t_end: float) -> Footstep:
    return Footstep(x=x, y=0.0, yaw=0.0, side=side, t_start=t_start, t_end=t_end)


def test_steps_begun_keep_supports_and_the_swing_in_the_air_only():
    left = [_step("left", 0.0, 0.0, 1.0), _step("left", 0.1, 1.4, 2.4), _step("left", 0.2, 2.8, 4)]
    right = [_step("right", 0.0, 0.0, 1.7), _step("right", 0.15, 2.1, 3.1)]
    assert steps_begun(left, 1.2) == left[:2]  # the left foot swings (lifted at 1.0)
    assert steps_begun(right, 1.2) == right[:1]  # the right one has not lifted: it stays
    assert (steps_begun(left, 0.5), steps_begun(right, 0.5)) == (left[:1], right[:1])


def _walk(world, poses, ticks: int) -> list[Footstep]:
    """Robot 1 paces 8 steps of 12 mm from t = 0.2 s (left first), CoM held; its steps."""
    g = world.scenario.gait
    x, y, _ = poses[1]
    steps = pace_steps(x, y, 0.0, 8, 0.012, 0.2, g.step_duration, g.double_support_ratio, 0.1)
    for _ in range(ticks):
        world.step({1: com_cmd(world, 1, *poses[1])}, footsteps={1: steps})
    return steps


def test_an_empty_footstep_list_leaves_the_feet_where_they_are():
    """A restarted agent publishes no steps: its feet stay where they are, not at the start."""
    world = default_world()
    poses = start_poses(world)
    _walk(world, poses, 150)  # 2.5 s: steps landed 3-4 cm ahead
    walked = world.truth().robots[0].feet
    world.step({1: com_cmd(world, 1, *poses[1])}, footsteps={1: []})
    assert world.truth().robots[0].feet == walked


def test_a_robot_whose_agent_is_gone_lands_its_swing_foot_and_steps_no_more():
    world = default_world()
    poses = start_poses(world)
    steps = _walk(world, poses, 72)  # 1.2 s: the left foot swings to step 3 (lands at 1.4 s)
    world.end_steps(1)
    for _ in range(120):
        world.step({1: com_cmd(world, 1, *poses[1])})
    left, right = world.truth().robots[0].feet
    assert left[0] == steps[2].x  # landed where its step was
    assert right[0] == steps[1].x  # in support then, it never lifted for step 4


def test_the_sensors_say_the_steps_ended_until_new_footsteps_come():
    world = default_world()
    poses = start_poses(world)
    _walk(world, poses, 30)
    assert not world.sensors(1).steps_ended
    world.end_steps(1)
    world.step({1: com_cmd(world, 1, *poses[1])})
    assert world.sensors(1).steps_ended and not world.sensors(2).steps_ended
    world.step({1: com_cmd(world, 1, *poses[1])}, footsteps={1: []})
    assert not world.sensors(1).steps_ended
