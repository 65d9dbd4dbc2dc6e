"""What the world does on a lockstep tick whose commands did not all come in time.

Plain functions over the commands still missing after ``sim.lockstep_timeout_s``
(:data:`Missing`), so the rule reads apart from the service that waits:

- a CoM command missing: the world holds (the bases' watchdog, ``SimWorld.hold``, a
  controlled stop on each base's own servo);
- only arm commands missing: the tick steps on the CoM commands, and each robot whose agent
  is silent keeps its arms on their last targets, finishes the step it is in and takes no
  other (``World.end_steps``, as when the agent's token goes). Its last footsteps run
  seconds ahead, and walked on they would carry the feet away from a CoM the MPC, still
  commanding, brings to rest along its own gradual stop. Holding the bases there instead
  would stop them where the MPC's state, which goes on, does not have them, and its next
  command would jerk them back (the measured ZMP out of support).
"""

from __future__ import annotations

from typing import Literal

Missing = tuple[Literal["com_cmd", "arm_cmd"], int]
"""A command of the tick not yet in: its kind and its robot."""


def bases_uncommanded(missing: list[Missing]) -> bool:
    """Whether a base is without its tick's CoM command: the world holds."""
    return any(kind == "com_cmd" for kind, _ in missing)


def silent_agents(missing: list[Missing]) -> set[int]:
    """The robots whose agent's arm command is missing: they take no new step."""
    return {robot for kind, robot in missing if kind == "arm_cmd"}


def described(missing: list[Missing]) -> str:
    """``missing`` in words, for the simulator's error topic and log."""
    return ", ".join(f"{kind} {robot}" for kind, robot in missing)


def consequence(missing: list[Missing]) -> str:
    """What the world does about ``missing``, in words, for the error topic and log."""
    if bases_uncommanded(missing):
        return "holding still"
    return "its robot's arms keep their targets and it takes no new step"
