"""Validation of a tick's commands: what is refused, with which reason, as the sender's fault."""

import math

import msgspec
import pytest

from common.errors import Rejected
from common.messages import ArmCmd, ComCmd, Footstep, header
from common.robot_model import ARM_JOINTS
from services.simulator.commands import MAX_COMMAND_LAG, check_commands, check_tick


def _com(robot: int, **fields: object) -> ComCmd:
    cmd = ComCmd(
        header=header(0.0, 0, "central_mpc", 0),
        robot=robot,
        com=[0.5, 1.0],
        com_vel=[0.1, 0.0],
        com_acc=[0.0, 0.0],
        yaw=0.0,
    )
    return msgspec.structs.replace(cmd, **fields)


def _arm(robot: int, targets: dict[str, float]) -> ArmCmd:
    return ArmCmd(header=header(0.0, 0, "robot_agent", 0), robot=robot, joint_targets=targets)


def _step(x: float) -> Footstep:
    return Footstep(x=x, y=0.0, yaw=0.0, side="left", t_start=0.0, t_end=1.0)


def test_well_formed_commands_for_both_robots_pass():
    arms = {r: _arm(r, dict.fromkeys(ARM_JOINTS, 0.1)) for r in (1, 2)}
    check_commands({1: _com(1), 2: _com(2)}, arms, {1: [_step(0.1)], 2: []})


@pytest.mark.parametrize(
    "com, arm, steps, reason",
    [
        ({3: _com(3)}, {}, {}, "com_cmd for unknown robot 3"),
        ({2: _com(1)}, {}, {}, "com_cmd keyed for robot 2 carries robot 1"),
        ({}, {1: _arm(2, {})}, {}, "arm_cmd keyed for robot 1 carries robot 2"),
        ({1: _com(1, com=[0.5])}, {}, {}, "need 2 values"),
        ({1: _com(1, com_acc=[0.0, math.inf])}, {}, {}, "non-finite value"),
        ({1: _com(1, yaw=math.nan)}, {}, {}, "non-finite value"),
        ({}, {1: _arm(1, {"tail": 0.0})}, {}, r"unknown joints \['tail'\]"),
        ({}, {1: _arm(1, {ARM_JOINTS[0]: math.nan})}, {}, "non-finite target"),
        ({}, {}, {0: []}, "footsteps for unknown robot 0"),
        ({}, {}, {1: [_step(math.nan)]}, "footsteps of robot 1: non-finite value"),
    ],
)
def test_a_command_the_world_cannot_apply_is_rejected_with_its_reason(com, arm, steps, reason):
    with pytest.raises(Rejected, match=reason):
        check_commands(com, arm, steps)


@pytest.mark.parametrize("tick", [100, 100 - MAX_COMMAND_LAG])
def test_a_command_of_the_current_or_a_recent_tick_is_taken(tick: int) -> None:
    check_tick("com_cmd", 1, tick, 100)


@pytest.mark.parametrize(
    ("tick", "says"),
    [(10**15, "ahead of the simulator's 100"), (101, "ahead"), (99 - MAX_COMMAND_LAG, "behind")],
)
def test_a_command_far_from_the_simulators_tick_is_refused_not_taken_as_a_reset(
    tick: int, says: str
) -> None:
    with pytest.raises(Rejected, match=f"arm_cmd of robot 2 for tick {tick}.*{says}"):
        check_tick("arm_cmd", 2, tick, 100)
