"""Validation of the commands of a tick: CoM references, arm targets, footsteps.

The message types check the wire format; structs built in Python skip those checks, so
:func:`check_commands` checks what the simulator relies on (robot ids and keys, vector
lengths, known joints, finite values: m, m/s, m/s², rad, s) before anything changes, so a
refused tick changes nothing.
"""

from __future__ import annotations

import math

from common import pair
from common.errors import Rejected
from common.messages import ArmCmd, ComCmd, Footstep
from common.robot_model import ARM_JOINTS

_ARM_SET = frozenset(ARM_JOINTS)

MAX_COMMAND_LAG = 600
"""Ticks a command may lag the simulator's tick (10 s at 60 Hz, far beyond a real-time
run's delay); an older one is refused, as is one of a tick not yet published."""


def check_tick(kind: str, robot: int, tick: int, current: int) -> None:
    """Raise :class:`Rejected` unless a ``kind`` command of ``robot`` stamped ``tick`` can be
    for the simulator's tick ``current``: not ahead of it (that tick has no sensors yet, and
    the command would stand in for every tick up to it), at most :data:`MAX_COMMAND_LAG`
    behind. A command never resets the simulator: only ``cmd/sim/reset`` does."""
    if tick > current:
        raise Rejected(
            f"{kind} of robot {robot} for tick {tick}, ahead of the simulator's {current}"
        )
    if tick < current - MAX_COMMAND_LAG:
        raise Rejected(
            f"{kind} of robot {robot} for tick {tick}, more than {MAX_COMMAND_LAG} ticks "
            f"behind the simulator's {current}"
        )


def check_commands(
    com_cmds: dict[int, ComCmd],
    arm_cmds: dict[int, ArmCmd],
    footsteps: dict[int, list[Footstep]],
    joints: frozenset[str] = _ARM_SET,
) -> None:
    """Raise :class:`Rejected` (with the reason) unless every command can be applied.

    ``joints``: the joints an ``arm_cmd`` may name (the cart-table's arm joints by default).

    Refused: a command for an unknown robot, a command whose ``robot`` field does not match
    its key, a CoM command without 2 values per vector, an unknown arm joint, a non-finite
    value anywhere.
    """
    for kind, cmds in (("com_cmd", com_cmds), ("arm_cmd", arm_cmds)):
        for robot, cmd in cmds.items():
            if robot not in pair.ROBOTS:
                raise Rejected(f"{kind} for unknown robot {robot!r}")
            if cmd.robot != robot:
                raise Rejected(f"{kind} keyed for robot {robot} carries robot {cmd.robot}")
    for robot, cmd in com_cmds.items():
        values = [*cmd.com, *cmd.com_vel, *cmd.com_acc, cmd.yaw]
        if len(cmd.com) != 2 or len(cmd.com_vel) != 2 or len(cmd.com_acc) != 2:
            raise Rejected(f"com_cmd of robot {robot}: com, com_vel, com_acc need 2 values")
        if not all(math.isfinite(v) for v in values):
            raise Rejected(f"com_cmd of robot {robot} has a non-finite value")
    for robot, cmd in arm_cmds.items():
        unknown = set(cmd.joint_targets) - joints
        if unknown:
            raise Rejected(f"arm_cmd of robot {robot}: unknown joints {sorted(unknown)}")
        if not all(math.isfinite(v) for v in cmd.joint_targets.values()):
            raise Rejected(f"arm_cmd of robot {robot} has a non-finite target")
    for robot, steps in footsteps.items():
        if robot not in pair.ROBOTS:
            raise Rejected(f"footsteps for unknown robot {robot!r}")
        for s in steps:
            if not all(math.isfinite(v) for v in (s.x, s.y, s.yaw, s.t_start, s.t_end)):
                raise Rejected(f"footsteps of robot {robot}: non-finite value")
