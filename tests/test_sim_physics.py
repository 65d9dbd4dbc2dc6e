"""Physics sanity of the simulator: ZMP, hand loads, CoM tracking, arm stiffness."""

import math

import numpy as np
import pytest

from common.messages import PayloadCmd
from common.robot_model import PITCH_LEVERS
from tests.sim_helpers import com_cmd, default_world, start_poses


def _expected_static_zmp(world, rt):
    """Eq. 2 with ẍ = 0: whole-robot weight at its CoM plus the hand load at the hands.

    p_x = (Σ r_x F_z − Σ r_z F_x) / Σ F_z over the robot's weight and the table's force on the
    hands (applied at the mean hand position: the layout is left/right symmetric).
    """
    M, g = world.scenario.model.M, world.scenario.model.g
    c = np.array(rt.com)
    h = np.mean(np.array(rt.hands), axis=0)
    F = np.array(rt.hand_force)
    fz = -M * g + F[2]
    px = (c[0] * -M * g + h[0] * F[2] - h[2] * F[0]) / fz
    py = (c[1] * -M * g + h[1] * F[2] - h[2] * F[1]) / fz
    return np.array([px, py])


@pytest.mark.parametrize("payload", [0.0, 1.13, 2.23])
def test_standing_zmp_is_com_plus_hand_load_moment(payload):
    world = default_world()
    world.apply(PayloadCmd(mass=payload))
    for _ in range(90):
        world.hold()
    for rt in world.truth().robots:
        # two independent paths: shoulder F/T sensors + torso dynamics vs hand constraint forces
        np.testing.assert_allclose(rt.zmp, _expected_static_zmp(world, rt), atol=1e-3)
        assert rt.zmp_in_support
        # and the hand load pulls the ZMP toward the table (eq. 5 sign)
        ahead = (np.array(rt.zmp) - np.array(rt.com[:2])) @ np.array(
            [math.cos(rt.yaw), math.sin(rt.yaw)]
        )
        assert ahead > 0.0


def test_payload_of_1_13_kg_adds_about_5_5_newton_per_robot():
    world = default_world()
    for _ in range(60):
        world.hold()
    before = [rt.hand_force[2] for rt in world.truth().robots]
    world.apply(PayloadCmd(mass=1.13))
    for _ in range(120):
        world.hold()
    after = [rt.hand_force[2] for rt in world.truth().robots]
    for b, a in zip(before, after, strict=True):
        # section 8.2.2: 1.13 kg · 9.81 / 2 = 5.54 N more on each robot's hands (downwards)
        assert b - a == pytest.approx(1.13 * 9.81 / 2, rel=0.03)
    assert world.truth().carried_mass == pytest.approx(0.3 + 1.13)


def test_com_tracks_a_commanded_trajectory():
    """Both robots walk 6 cm along the axis in 3 s (cosine profile, 3 cm/s peak).

    The torso PD (30 rad/s, critically damped, acceleration feed-forward) keeps the true
    CoM within 2 mm of the reference; the residual is the table coupling and the arm sway.
    """
    world = default_world()
    poses = start_poses(world)
    D, Tm = 0.06, 3.0
    worst = 0.0
    for _ in range(int(Tm / world.T) + 30):
        t = min(world.time + world.T, Tm)  # the reference at the end of the tick
        s = 0.5 * (1 - math.cos(math.pi * t / Tm))
        ds = 0.5 * math.pi / Tm * math.sin(math.pi * t / Tm) if t < Tm else 0.0
        dds = 0.5 * (math.pi / Tm) ** 2 * math.cos(math.pi * t / Tm) if t < Tm else 0.0
        cmds = {
            r: com_cmd(
                world, r, poses[r][0] + D * s, poses[r][1], poses[r][2], vx=D * ds, ax=D * dds
            )
            for r in (1, 2)
        }
        world.step(cmds)
        for r, rt in zip((1, 2), world.truth().robots, strict=True):
            err = math.hypot(rt.com[0] - cmds[r].com[0], rt.com[1] - cmds[r].com[1])
            worst = max(worst, err)
    assert worst < 2e-3
    tr = world.truth()
    assert tr.table[0] == pytest.approx(world.scenario.world.start.x + D, abs=2e-3)


def test_arm_error_grows_with_pulling_force_at_the_configured_stiffness():
    """Robot 2 backs away by d: the hands (K per robot, in series: K_eq = K/2) pull by K_eq d,
    and the shoulder-pitch error grows by (F/2) · lever / kp (eq. 28) on each arm."""
    world = default_world()
    poses = start_poses(world)
    for _ in range(60):
        world.hold()
    t0 = world.truth().robots[1]
    e0 = world.sensors(2).motor_position_errors["l_shoulder_pitch"]
    d = 0.02
    x2, y2, yaw2 = poses[2]
    for k in range(180):  # 1 s ramp, 2 s hold
        s = min(1.0, (k + 1) / 60)
        cmds = {
            1: com_cmd(world, 1, *poses[1]),
            2: com_cmd(world, 2, x2 + d * s, y2, yaw2),
        }
        world.step(cmds)
    t1 = world.truth().robots[1]
    e1 = world.sensors(2).motor_position_errors["l_shoulder_pitch"]
    k_hand = world.scenario.arm.hand_stiffness
    df = t1.hand_force[0] - t0.hand_force[0]  # the table pulls robot 2 back (−x)
    # Per robot: the servo stiffness K plus the geometric stiffness of the hands hanging 6 cm
    # below the wrists under the table's weight (a pendulum: |F_z| / l_hand); both robots in
    # series. 10 %: the posture is not exactly nominal under load.
    k_robot = k_hand + abs(t0.hand_force[2]) / PITCH_LEVERS["wrist_pitch"]
    assert -df / d == pytest.approx(k_robot / 2, rel=0.1)
    assert 50.0 / 2 <= -df / d <= 100.0  # the paper's 50-100 N/m per robot
    de = e1 - e0
    expected = (-df / 2) * PITCH_LEVERS["shoulder_pitch"] / world.scenario.arm.servo_kp
    assert abs(de) == pytest.approx(expected, rel=0.3)
    assert abs(de) > 5 * world.scenario.sim.encoder_resolution  # well above the encoder step


def test_the_sensors_report_the_com_reference_the_base_holds_once_commanded():
    """None from the reset to the first CoM command, then that command's CoM, kept while no
    newer one comes (the setpoint a position-controlled robot reports back)."""
    world = default_world()
    poses = start_poses(world)
    world.step()
    assert world.sensors(1).com_reference is None
    cmd = com_cmd(world, 1, poses[1][0] + 0.01, poses[1][1], poses[1][2])
    world.step({1: cmd})
    world.step()
    assert world.sensors(1).com_reference == cmd.com
    assert world.sensors(2).com_reference is None
    world.reset()
    assert world.sensors(1).com_reference is None


def test_settled_bases_rest_on_the_reference_their_sensors_report():
    """The MPC gone mid-step: its last command carries velocity and acceleration; settled,
    the base rests on the reference its sensors report (to within 1 mm)."""
    world = default_world()
    poses = start_poses(world)
    x, y, yaw = poses[1]
    cmd = com_cmd(world, 1, x, y + 0.002, yaw, vy=0.12, ay=0.6)
    world.step({1: cmd})
    world.settle_references()
    for _ in range(60):
        world.step()
    reference = world.sensors(1).com_reference
    com = world.truth().robots[0].com
    assert math.hypot(com[0] - reference[0], com[1] - reference[1]) < 1e-3


def test_the_watchdog_hold_brakes_a_moving_base_on_its_servo_without_a_jump():
    """Both bases at their peak speed (6 cm in 3 s, a cosine profile: 3.1 cm/s) when the
    commands stop (``SimWorld.hold``, a lockstep timeout): each brakes on its own servo
    from the same force, so the deceleration peaks near ω·v/e, under a fifth of stopping at
    once (2ζω·v), and the measured ZMP stays inside the support polygon."""
    world = default_world()
    poses = start_poses(world)
    D, Tm = 0.06, 3.0
    while world.time + world.T <= Tm / 2:  # accelerate to the profile's peak speed
        t = world.time + world.T
        s = 0.5 * (1 - math.cos(math.pi * t / Tm))
        ds = 0.5 * math.pi / Tm * math.sin(math.pi * t / Tm)
        dds = 0.5 * (math.pi / Tm) ** 2 * math.cos(math.pi * t / Tm)
        world.step(
            {
                r: com_cmd(
                    world, r, poses[r][0] + D * s, poses[r][1], poses[r][2], vx=D * ds, ax=D * dds
                )
                for r in (1, 2)
            }
        )
    v = abs(world.truth().robots[0].com_vel[0])
    assert v == pytest.approx(0.5 * math.pi * D / Tm, rel=0.05)
    braking = []
    for _ in range(30):
        world.hold()
        truth = world.truth()
        assert all(rt.zmp_in_support for rt in truth.robots), world.tick
        braking.append(max(abs(rt.com_acc[0]) for rt in truth.robots))
    sim = world.scenario.sim
    w = sim.com_bandwidth
    assert max(braking) <= 1.25 * w * v / math.e, braking
    assert max(braking) < 0.2 * 2 * sim.com_damping_ratio * w * v
    assert abs(world.truth().robots[0].com_vel[0]) < 0.05 * v  # at rest within half a second
