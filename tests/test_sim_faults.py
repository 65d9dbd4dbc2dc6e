"""Each fault shows in the truth data; a malformed or meaningless fault changes nothing."""

import math

import msgspec
import numpy as np
import pytest

from common.errors import Rejected
from common.messages import (
    DecodeError,
    DropoutCmd,
    PayloadCmd,
    PushCmd,
    ResetCmd,
    SlipCmd,
    decode,
    encode,
)
from tests.sim_helpers import com_cmd, default_world, start_poses


def _settled():
    world = default_world()
    for _ in range(30):
        world.hold()
    return world


def test_slip_shifts_torso_and_feet_at_once_and_odometry_does_not_see_it():
    world = _settled()
    before = world.truth().robots[1]
    odo = world.sensors(2).odometry
    world.apply(SlipCmd(robot=2, dx=0.02))
    after = world.truth().robots[1]
    assert after.com[0] - before.com[0] == pytest.approx(0.02, abs=1e-3)
    for fb, fa in zip(before.feet, after.feet, strict=True):
        assert fa[0] - fb[0] == pytest.approx(0.02, abs=1e-9)
    # the robot keeps standing in its own (shifted) frame: it does not walk back
    for _ in range(60):
        world.hold()
    assert world.truth().robots[1].com[0] - before.com[0] == pytest.approx(0.02, abs=2e-3)
    # odometry noise is 2 mm (1 sigma): the 2 cm slip is not in it
    assert abs(world.sensors(2).odometry[0] - odo[0]) < 0.01
    # the hands now pull robot 2 back (≈ K_eq · 2 cm)
    assert world.truth().robots[1].hand_force[0] < before.hand_force[0] - 0.5


def test_push_moves_the_measured_zmp_for_its_duration():
    world = _settled()
    z0 = world.truth().robots[0].zmp[0]
    world.apply(PushCmd(robot=1, fx=5.0, duration_s=0.5))
    for _ in range(15):  # 0.25 s: the torso PD (30 rad/s) has taken the push over
        world.hold()
    during = world.truth().robots[0]
    # the legs resist the push: ZMP shift ≈ −z_c F / f_n = z_c · 5 N / ((M + m0/2) g)
    expected = 0.315 * 5.0 / ((5.1 + 0.15) * 9.81)
    assert during.zmp[0] - z0 == pytest.approx(expected, rel=0.15)
    for _ in range(60):
        world.hold()
    assert world.truth().robots[0].zmp[0] == pytest.approx(z0, abs=1e-3)


def test_payload_change_shows_in_truth_and_loads_the_arms():
    world = _settled()
    e0 = world.sensors(1).motor_position_errors["l_shoulder_pitch"]
    world.apply(PayloadCmd(mass=2.0))
    for _ in range(60):
        world.hold()
    tr = world.truth()
    assert tr.payload == 2.0
    assert tr.carried_mass == pytest.approx(2.3)
    assert abs(world.sensors(1).motor_position_errors["l_shoulder_pitch"] - e0) > 0.01


def test_dropout_silences_a_robot_for_n_ticks():
    world = _settled()
    world.apply(DropoutCmd(robot=1, ticks=3))
    assert world.truth().dropouts == [3, 0]
    silent = []
    for _ in range(4):
        silent.append(world.sensors(1) is None)
        assert world.sensors(2) is not None
        world.hold()
    assert silent == [True, True, True, False]


def test_reset_returns_to_the_start_bitwise():
    world = default_world()
    fresh = encode(world.truth())
    poses = start_poses(world)
    world.apply(PayloadCmd(mass=1.0))
    world.apply(SlipCmd(robot=1, dx=0.01))
    for _ in range(20):
        world.step({1: com_cmd(world, 1, poses[1][0] + 0.01, poses[1][1], poses[1][2])})
    world.apply(ResetCmd())
    assert world.tick == 0
    assert encode(world.truth()) == fresh


@pytest.mark.parametrize(
    "fault, reason",
    [
        (SlipCmd(robot=3, dx=0.02), "robot must be 1 or 2"),
        (SlipCmd(robot=1, dx=float("nan")), "finite"),
        (SlipCmd(robot=1, dx=5.0), "slip_max"),
        (PushCmd(robot=0, fx=1.0, duration_s=1.0), "robot must be 1 or 2"),
        (PushCmd(robot=1, fx=1.0, duration_s=-1.0), "duration_s"),
        (PushCmd(robot=1, fx=1e6, duration_s=1.0), "push_max"),
        (PayloadCmd(mass=5.0), "payload mass"),
        (PayloadCmd(mass=-0.1), "payload mass"),
        (DropoutCmd(robot=2, ticks=0), "ticks"),
        ("slip", "not a simulator fault"),
    ],
)
def test_bad_fault_is_rejected_and_changes_nothing(fault, reason):
    world = _settled()
    before = encode(world.truth())
    with pytest.raises(Rejected, match=reason):
        world.apply(fault)
    assert encode(world.truth()) == before
    world.hold()
    ref = _settled()
    ref.hold()
    assert encode(world.truth()) == encode(ref.truth())


def test_malformed_fault_payloads_are_rejected_by_the_message_types():
    for raw, kind in [
        (b'{"robot": 3, "dx": 0.02}', SlipCmd),
        (b'{"mass": 9}', PayloadCmd),
        (b'{"robot": 1, "fx": 1}', PushCmd),
        (b'{"robot": 1, "ticks": "x"}', DropoutCmd),
    ]:
        with pytest.raises(DecodeError):
            decode(raw, kind)


def test_bad_step_command_is_rejected_and_changes_nothing():
    world = _settled()
    before = encode(world.truth())
    poses = start_poses(world)
    bad = com_cmd(world, 1, *poses[1])
    with pytest.raises(Rejected, match="unknown robot"):
        world.step({3: bad})
    with pytest.raises(Rejected, match="carries robot 1"):
        world.step({2: bad})
    nan = msgspec.structs.replace(bad, com=[math.nan, 0.0])
    with pytest.raises(Rejected, match="non-finite"):
        world.step({1: nan})
    assert world.tick == 30
    assert encode(world.truth()) == before
    assert np.isfinite(world.truth().robots[0].com).all()
