"""The simulator's speed-ups change nothing observable.

- the per-tick measurement cache (ZMP shared by sensors() and truth()) never goes stale and
  does not depend on the call order;
- MuJoCo's sensors, disabled inside a tick, are those of the tick's state at its end;
- the sensor noise is the documented stream ``default_rng([seed, robot, tick])`` drawn with
  successive ``normal(0, sigma, n)`` calls.
"""

import copy

import mujoco
import numpy as np

from common.messages import SlipCmd, encode
from tests.sim_helpers import com_cmd, default_world, start_poses


def _walked(n: int = 20):
    world = default_world()
    poses = start_poses(world)
    for k in range(n):
        x = 0.001 * (k + 1)
        world.step(
            {
                r: com_cmd(world, r, poses[r][0] + x, poses[r][1], poses[r][2], vx=0.06)
                for r in (1, 2)
            }
        )
    return world


def test_call_order_and_repeats_give_the_same_bytes():
    a, b = _walked(), _walked()
    first_a = [encode(a.sensors(1)), encode(a.sensors(2)), encode(a.truth())]
    first_b = [encode(b.truth()), encode(b.sensors(2)), encode(b.sensors(1))]
    assert first_a == [first_b[2], first_b[1], first_b[0]]
    assert [encode(a.sensors(1)), encode(a.sensors(2)), encode(a.truth())] == first_a


def test_cache_is_refreshed_by_a_slip_within_the_tick():
    warm, cold = _walked(), _walked()
    warm.truth(), warm.sensors(1)  # fill the cache before the slip
    for w in (warm, cold):
        w.apply(SlipCmd(robot=1, dx=0.02))
    assert encode(warm.truth()) == encode(cold.truth())
    assert encode(warm.sensors(1)) == encode(cold.sensors(1))


def test_sensordata_is_that_of_the_tick_state_and_flags_are_restored():
    world = _walked()
    assert world.model.opt.disableflags == 0
    ref = copy.copy(world.data)
    mujoco.mj_forward(world.model, ref)
    np.testing.assert_array_equal(world.data.sensordata, ref.sensordata)


def test_noise_is_the_documented_stream():
    world = _walked()
    sim = world.scenario.sim
    ri = world.index.robots[2]
    rng = np.random.default_rng([sim.seed, 2, world.tick])
    acc = world.data.sensordata[ri.imu_acc : ri.imu_acc + 3] + rng.normal(0, sim.imu_noise, 3)
    gyro = world.data.sensordata[ri.imu_gyro : ri.imu_gyro + 3] + rng.normal(0, sim.gyro_noise, 3)
    s = world.sensors(2)
    assert s.imu_acc == acc.tolist()
    assert s.imu_gyro == gyro.tolist()
