"""The base drive within a tick: feet on their footsteps, the base's PD and feed-forward."""

import math

import numpy as np

from common.messages import Footstep
from services.simulator.state import start_state
from tests.sim_helpers import default_world


def test_a_substep_puts_a_supporting_foot_on_its_footstep_shifted_by_the_slip():
    world = default_world()
    robots = {r: start_state(world.scenario, r, 0.0) for r in (1, 2)}
    step = Footstep(x=0.7, y=0.4, yaw=0.3, side="left", t_start=0.0, t_end=1.0)
    robots[1].steps = {"left": [step], "right": []}
    robots[1].slip_offset = np.array([0.02, -0.01])
    world.drive.run(robots, [0.5], t_end=0.5)
    left = world.index.robots[1].feet[0]
    pos, quat = world.data.mocap_pos[left], world.data.mocap_quat[left]
    assert pos.tolist() == [0.7 + 0.02, 0.4 - 0.01, 0.0]
    assert quat.tolist() == [math.cos(0.15), 0.0, 0.0, math.sin(0.15)]


def test_a_base_at_rest_on_its_reference_gets_the_feed_forward_force_only():
    world = default_world()
    world.data.qvel[:] = 0.0
    robots = {r: start_state(world.scenario, r, 0.0) for r in (1, 2)}
    for robot, st in robots.items():
        q0 = int(world.index.robots[robot].base_qpos[0])
        x, y, yaw = world.data.qpos[q0 : q0 + 3].tolist()
        st.com_ref, st.yaw_ref = np.array([x, y]), yaw
        st.com_acc = np.array([0.5, -0.25])
    world.drive.run(robots, [0.0], t_end=0.0)
    M = world.scenario.model.M
    for robot in (1, 2):
        a0 = int(world.index.robots[robot].base_act[0])
        assert world.data.ctrl[a0 : a0 + 3].tolist() == [M * 0.5, M * -0.25, 0.0]


def test_the_arm_servos_take_their_targets_for_the_tick():
    world = default_world()
    robots = {r: start_state(world.scenario, r, 0.0) for r in (1, 2)}
    joint = next(iter(robots[2].arm_targets))
    robots[2].arm_targets[joint] = 0.2
    world.drive.run(robots, [0.0], t_end=None)
    assert world.data.ctrl[world.index.robots[2].arm_act[joint]] == 0.2
    assert world.data.ctrl[world.index.robots[1].arm_act[joint]] == 0.0
