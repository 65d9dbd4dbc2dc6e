"""The sensor model: quantized encoders, a slip the odometry does not see, seeded drift."""

import math

import numpy as np

from services.simulator.state import start_state
from tests.sim_helpers import default_world


def test_the_encoders_read_whole_steps_of_the_resolution():
    world = default_world()
    res = world.scenario.sim.encoder_resolution
    for q in world.sensors(1).joint_positions.values():
        assert math.isclose(q / res, round(q / res), abs_tol=1e-9)


def test_the_motor_position_errors_are_targets_minus_encoder_readings():
    world = default_world()
    s = world.sensors(2)
    assert s.motor_position_errors == {j: 0.0 - q for j, q in s.joint_positions.items()}


def test_the_odometry_drift_grows_only_while_the_base_walks():
    world = default_world()
    sim, T = world.scenario.sim, world.T
    st = start_state(world.scenario, 1, 0.0)
    v0 = int(world.index.robots[1].base_dof[0])
    world.data.qvel[v0 : v0 + 2] = 0.0
    world.sensing.accumulate_drift(1, st)
    assert st.drift.tolist() == [0.0, 0.0]
    world.data.qvel[v0 : v0 + 2] = (0.1, 0.0)
    for _ in range(3):
        world.sensing.accumulate_drift(1, st)
    assert math.isclose(float(np.hypot(*st.drift)), 3 * sim.odometry_drift * T, rel_tol=1e-12)


def test_the_foot_forces_are_never_negative():
    world = default_world()
    st = start_state(world.scenario, 1, 0.0)
    header = world.sensors(1).header
    for tick in range(50):
        s = world.sensing.read(1, st, tick, header, {"left": 0.0, "right": 0.0})
        assert min(s.foot_forces.values()) >= 0.0


def test_the_com_reference_is_reported_only_once_commanded():
    world = default_world()
    st = start_state(world.scenario, 1, 0.0)
    header = world.sensors(1).header
    forces = {"left": 10.0, "right": 10.0}
    assert world.sensing.read(1, st, 0, header, forces).com_reference is None
    st.commanded = True
    assert world.sensing.read(1, st, 0, header, forces).com_reference == st.com_ref.tolist()
