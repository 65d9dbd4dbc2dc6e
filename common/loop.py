"""The same controllers composed in one process, without the bus: the deployment's loop.

Tick k here does what the deployment's processes do, in the same order and with the same
data (see the services' docstrings):

1. the world gives each robot's sensors (none during a dropout) and the truth of tick k;
2. each agent with sensors steps on them and on its partner's state of tick k − 1 (its
   newest from before k; :mod:`common.lockstep`, a peer receiver);
3. the MPC's :class:`~services.central_mpc.supervisor.Supervisor` — the safety policy of the
   MPC service — runs on both states and footsteps of tick k − 1 (of tick k on the first
   tick; a downstream receiver), both agents alive: it walks, stands or holds (a user stop,
   a silent robot);
4. the world applies the CoM commands and each robot's newest arm command and footsteps,
   as the simulator does with the latest it received, and steps to k + 1. A tick without
   CoM commands (nothing known to hold yet) holds still, as the simulator does when none
   come within its lockstep timeout.

:meth:`Composition.stop` and :meth:`Composition.resume` are ``cmd/stop`` and ``cmd/resume``
as each agent receives them, between two ticks.

It is the peer of the bus benchmark (bus overhead = the ratio of the two speeds), and a
fast closed loop for tuning and for tests of the controllers against MuJoCo physics.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from common import config as cfg
from common import lockstep
from common import messages as m
from common.ticks import ByTick
from services.central_mpc.controller import CentralMpc
from services.central_mpc.supervisor import Supervisor, TickControl
from services.planner.footsteps import plan_footsteps
from services.planner.search import Planner
from services.robot_agent.agent import AgentOutput, RobotAgent
from services.simulator.world import World, make_world

ROBOTS = (1, 2)
ALIVE = {1: True, 2: True}
"""Both agents run in this process: their liveliness never goes."""


@dataclass
class TickRecord:
    truth: m.Truth
    """The world at the tick's start."""
    states: dict[int, m.RobotState]
    """Each agent's state of this tick (absent: no sensors, no agent tick)."""
    plan: m.MpcPlan | None
    """The MPC's solved horizon (None: it stood or held)."""
    control: TickControl
    """What the supervisor did on this tick."""


@dataclass
class Composition:
    """World, two agents, the MPC's supervisor and the planner in one process."""

    scenario: cfg.Scenario
    world: World = field(init=False)
    agents: dict[int, RobotAgent] = field(init=False)
    supervisor: Supervisor = field(init=False)
    planner: Planner = field(init=False)

    def __post_init__(self) -> None:
        s = self.scenario
        self.world = make_world(s)
        self.agents = {i: RobotAgent(i, s) for i in ROBOTS}
        self.supervisor = Supervisor(CentralMpc(s.model, s.mpc, s.gait))
        self.planner = Planner(s)
        self._outputs = {i: ByTick[AgentOutput]() for i in ROBOTS}
        """Each agent's recent outputs by tick: the partner states and the MPC's inputs."""
        self._agents_rule = lockstep.Lockstep(own_first=False)
        self._mpc_rule = lockstep.Lockstep(own_first=True)

    @property
    def mpc(self) -> CentralMpc:
        return self.supervisor.mpc

    def send_goal(self, goal: tuple[float, float, float]) -> float:
        """Plan from the scenario's start (as the planner does before any state) and hand
        the plan, stamped now, to both agents (it takes effect ``fsm.plan_apply_delay``
        later, as in the deployment). Returns the sim time its last step ends, s (to within
        a tick: the schedule starts on a tick)."""
        start = self.scenario.world.start
        result = self.planner.plan((start.x, start.y, start.yaw), goal)
        steps = plan_footsteps(result.poses, self.scenario, self.planner.map)
        stamp = self.world.time
        for i in ROBOTS:
            self.agents[i].receive_plan(steps[i - 1], stamp)
        last_end = max(s.t_end for robot_steps in steps for s in robot_steps)
        return stamp + self.scenario.fsm.start_delay + last_end

    def stop(self, reason: str, robots: Iterable[int] = ROBOTS) -> None:
        """A user stop reaching the agents ``robots`` before the next tick, with ``reason``
        as their state's ``stop_requested`` (the agent service's is ``stop command: …``)."""
        for i in robots:
            self.agents[i].stop(reason)

    def resume(self, robots: Iterable[int] = ROBOTS) -> None:
        """``cmd/resume`` reaching the agents ``robots`` before the next tick."""
        for i in robots:
            self.agents[i].resume()

    def tick(self) -> TickRecord:
        w = self.world
        k = w.tick
        sensors = {i: w.sensors(i) for i in ROBOTS}
        truth = w.truth()
        partner_basis = self._agents_rule.basis(k)
        outs: dict[int, AgentOutput] = {}
        for i in ROBOTS:
            reading = sensors[i]
            if reading is None:
                continue  # dropout: no sensors, no agent tick
            partner = lockstep.read(self._outputs[3 - i], partner_basis)
            outs[i] = self.agents[i].step(reading, partner.state if partner else None)
        for i, out in outs.items():
            self._outputs[i].add(k, out)
        self._agents_rule.handled(k)
        # The MPC runs one tick behind the agents, as in the deployment.
        basis = self._mpc_rule.basis(k)
        self._mpc_rule.handled(k)
        inputs = {i: lockstep.read(self._outputs[i], basis) for i in ROBOTS}
        states = {i: o.state for i, o in inputs.items() if o is not None}
        footsteps = {i: list(o.footsteps.steps) if o else [] for i, o in inputs.items()}
        stamp = truth.header.stamp
        control = self.supervisor.tick(stamp, k, states, footsteps, ALIVE)
        header = m.Header(stamp=stamp, tick=k, sender="mpc", seq=0)
        plan = None if control.plan is None else control.plan.to_message(header)
        if control.commands is None:
            w.hold()
        else:
            newest = {i: o for i in ROBOTS if (o := self._outputs[i].newest()) is not None}
            w.step(
                {c.robot: c.to_message(header) for c in control.commands},
                {i: o.arm_cmd for i, o in newest.items()},
                {i: list(o.footsteps.steps) for i, o in newest.items()},
            )
        return TickRecord(truth, {i: o.state for i, o in outs.items()}, plan, control)

    def run(
        self, ticks: int, on_tick: Callable[[TickRecord], bool | None] | None = None
    ) -> list[TickRecord]:
        """Run ``ticks`` ticks; ``on_tick`` returning True stops early."""
        records = []
        for _ in range(ticks):
            rec = self.tick()
            records.append(rec)
            if on_tick is not None and on_tick(rec):
                break
        return records
