"""The world interface: what the simulator service and the in-process composition step.

A :class:`World` is a simulated pair of robots carrying the table, advanced one control tick
(``T`` s, ``ModelConfig.T``) at a time: it takes the commands of tick k, steps to k + 1, and
reports each robot's sensors and the ground truth of the current tick. Positions in m,
angles in rad, time in s, world frame unless a message field says otherwise
(common.messages). It knows nothing of the bus.

:func:`make_world` is the one place that chooses the world for a scenario, by
``[robot] model``: the cart-table robots of :class:`services.simulator.sim.SimWorld` (the
default) or the G1 humanoids of :class:`services.simulator.humanoid_world.HumanoidWorld`
(imported only then: it needs the ``g1`` extra).
"""

from __future__ import annotations

from typing import Protocol

from common.config import Scenario
from common.messages import ArmCmd, ComCmd, Footstep, Sensors, Truth
from services.simulator.sim import SimWorld


class World(Protocol):
    """A simulated pair stepped per control tick (see the module docstring)."""

    @property
    def T(self) -> float:
        """Control period, s."""
        ...

    @property
    def tick(self) -> int:
        """Control ticks done since the reset."""
        ...

    @property
    def time(self) -> float:
        """Simulation time of the current tick, s (tick · T)."""
        ...

    def reset(self) -> None:
        """Back to the scenario's start: the pair at rest, tick 0."""
        ...

    def step(
        self,
        com_cmds: dict[int, ComCmd] | None = None,
        arm_cmds: dict[int, ArmCmd] | None = None,
        footsteps: dict[int, list[Footstep]] | None = None,
    ) -> None:
        """Apply the commands of tick k, per robot id, and advance to tick k + 1.

        A robot missing from a dict keeps its last command of that kind.

        Raises:
            Rejected: a command the world refuses; nothing is changed.
        """
        ...

    def hold(self) -> None:
        """One tick with both robots holding still where they are (commands timed out)."""
        ...

    def settle_references(self) -> None:
        """The bases come to rest on their CoM references (their commander, the MPC, is
        gone)."""
        ...

    def end_steps(self, robot: int) -> None:
        """Robot ``robot`` finishes the step it is in and takes no other (its agent is
        gone), until new footsteps come; its sensors say so meanwhile
        (``Sensors.steps_ended``)."""
        ...

    def apply(self, fault: object) -> None:
        """Inject a fault (services.simulator.faults.FaultCmd), between ticks.

        Raises:
            Rejected: not a fault this world can apply; nothing is changed.
        """
        ...

    def sensors(self, robot: int, seq: int = 0, sender: str = "simulator") -> Sensors | None:
        """What robot ``robot``'s hardware measures at the current tick; None during a sensor
        dropout.

        Raises:
            Rejected: ``robot`` is not 1 or 2.
        """
        ...

    def truth(self, seq: int = 0, sender: str = "simulator") -> Truth:
        """Ground truth of the current tick (logs, plots, tests)."""
        ...


def make_world(scenario: Scenario) -> World:
    """The world ``scenario`` runs in: :class:`SimWorld` (cart-table, the default) or, for
    ``[robot] model = "g1"``, the humanoid world."""
    if scenario.robot.model == "g1":
        from services.simulator.humanoid_world import HumanoidWorld

        return HumanoidWorld(scenario)
    return SimWorld(scenario)
