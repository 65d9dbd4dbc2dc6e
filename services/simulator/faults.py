"""Faults the simulator can inject, and their semantic validation.

The wire format is validated by the message types (common.messages.*Cmd); structs built in
Python skip those checks, so :func:`check` validates the meaning again (robot id, finite
values, ranges) and raises :class:`~common.errors.Rejected` with a clear reason. The simulator
calls it before changing anything, so a rejected fault changes nothing.

Effects (applied by services.simulator.sim.SimWorld.apply):

- slip: the robot's torso and feet are shifted at once by (dx, dy), m, world; the robot does
  not know (its odometry, CoM commands and footsteps stay in its own, now shifted, frame) —
  the paper's 2 cm foot slip of section 8.1.
- push: a horizontal force (fx, fy), N, world, on the torso CoM during duration_s.
- payload: the mass on the table centre, kg (0 to 2.23).
- dropout: the robot's sensors are silent for N ticks.
- reset: back to the scenario's start.
"""

from __future__ import annotations

import math

from common.config import Fault, SimConfig
from common.errors import Rejected
from common.messages import DropoutCmd, PayloadCmd, PushCmd, ResetCmd, SlipCmd

FaultCmd = SlipCmd | PushCmd | PayloadCmd | DropoutCmd | ResetCmd
"""Every fault command the simulator accepts."""

PAYLOAD_MAX = 2.23
"""Largest payload, kg (the paper's range)."""


def _finite(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise Rejected(f"{name} must be a finite number, got {value!r}")


def _robot(value: object) -> None:
    if isinstance(value, bool) or value not in (1, 2):
        raise Rejected(f"robot must be 1 or 2, got {value!r}")


def check(cmd: object, sim: SimConfig) -> None:
    """Raise Rejected (with the reason) if ``cmd`` is not a fault the simulator can apply."""
    if isinstance(cmd, SlipCmd):
        _robot(cmd.robot)
        _finite("dx", cmd.dx)
        _finite("dy", cmd.dy)
        if math.hypot(cmd.dx, cmd.dy) > sim.slip_max:
            raise Rejected(
                f"slip of {math.hypot(cmd.dx, cmd.dy):.3f} m exceeds sim.slip_max {sim.slip_max} m"
            )
    elif isinstance(cmd, PushCmd):
        _robot(cmd.robot)
        _finite("fx", cmd.fx)
        _finite("fy", cmd.fy)
        _finite("duration_s", cmd.duration_s)
        if math.hypot(cmd.fx, cmd.fy) > sim.push_max:
            raise Rejected(f"push force exceeds sim.push_max {sim.push_max} N")
        if not 0.0 < cmd.duration_s <= 10.0:
            raise Rejected(f"push duration_s must be in (0, 10] s, got {cmd.duration_s}")
    elif isinstance(cmd, PayloadCmd):
        _finite("mass", cmd.mass)
        if not 0.0 <= cmd.mass <= PAYLOAD_MAX:
            raise Rejected(f"payload mass must be in [0, {PAYLOAD_MAX}] kg, got {cmd.mass}")
    elif isinstance(cmd, DropoutCmd):
        _robot(cmd.robot)
        if isinstance(cmd.ticks, bool) or not isinstance(cmd.ticks, int) or cmd.ticks < 1:
            raise Rejected(f"dropout ticks must be a positive integer, got {cmd.ticks!r}")
    elif isinstance(cmd, ResetCmd):
        pass
    else:
        raise Rejected(f"not a simulator fault command: {type(cmd).__name__}")


def from_config(fault: Fault) -> FaultCmd:
    """The command a scenario fault (``world.faults``) stands for."""
    if fault.kind == "slip":
        return SlipCmd(robot=fault.robot, dx=fault.dx, dy=fault.dy)
    if fault.kind == "push":
        return PushCmd(robot=fault.robot, fx=fault.fx, fy=fault.fy, duration_s=fault.duration_s)
    if fault.kind == "payload":
        return PayloadCmd(mass=fault.mass)
    if fault.kind == "dropout":
        return DropoutCmd(robot=fault.robot, ticks=fault.ticks)
    raise Rejected(f"unknown fault kind {fault.kind!r}")
