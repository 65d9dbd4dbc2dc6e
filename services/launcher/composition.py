"""The same controllers composed in one process, without the bus.

Tick k here does what the deployment's processes do, in the same order and with the same
data (see the services' docstrings):

1. the world gives each robot's sensors and the truth of tick k;
2. each agent steps on its own sensors and its partner's state of tick k − 1;
3. the MPC steps on both states and footsteps of tick k − 1 (of tick k on the first tick),
   with the summed mass shares: it runs one tick behind the agents, as in the deployment;
4. the world applies the CoM, arm and footstep commands and steps to k + 1.

It is the peer of the bus benchmark (bus overhead = the ratio of the two speeds), and a
fast closed loop for tuning and for tests of the controllers against MuJoCo physics.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from common import config as cfg
from common import messages as m
from services.central_mpc.controller import CentralMpc
from services.planner.footsteps import plan_footsteps
from services.planner.search import Planner
from services.robot_agent.agent import AgentOutput, RobotAgent
from services.simulator.sim import SimWorld


@dataclass
class TickRecord:
    truth: m.Truth
    states: dict[int, m.RobotState]
    plan: m.MpcPlan | None


@dataclass
class Composition:
    """World, two agents, the MPC and the planner in one process."""

    scenario: cfg.Scenario
    world: SimWorld = field(init=False)
    agents: dict[int, RobotAgent] = field(init=False)
    mpc: CentralMpc = field(init=False)
    planner: Planner = field(init=False)

    def __post_init__(self) -> None:
        s = self.scenario
        self.world = SimWorld(s)
        self.agents = {i: RobotAgent(i, s) for i in (1, 2)}
        self.mpc = CentralMpc(s.model, s.mpc, s.gait)
        self.planner = Planner(s)
        self._before: dict[int, AgentOutput] | None = None
        """Each agent's newest output from before this tick (None before the first tick): the
        partner state an agent steps on, and the MPC's inputs."""

    def send_goal(self, goal: tuple[float, float, float]) -> float:
        """Plan from the scenario's start (as the planner does before any state) and hand
        the plan, stamped now, to both agents (it takes effect ``fsm.plan_apply_delay``
        later, as in the deployment). Returns the sim time its last step ends, s (to within
        a tick: the schedule starts on a tick)."""
        start = self.scenario.world.start
        result = self.planner.plan((start.x, start.y, start.yaw), goal)
        steps = plan_footsteps(result.poses, self.scenario, self.planner.map)
        stamp = self.world.time
        for i in (1, 2):
            self.agents[i].receive_plan(steps[i - 1], stamp)
        last_end = max(s.t_end for robot_steps in steps for s in robot_steps)
        return stamp + self.scenario.fsm.start_delay + last_end

    def tick(self) -> TickRecord:
        w = self.world
        sensors = {i: w.sensors(i) for i in (1, 2)}
        truth = w.truth()
        before = self._before or {}
        outs = {}
        for i in (1, 2):
            reading = sensors[i]
            if reading is None:
                continue  # dropout: no sensors, no agent tick
            partner = before.get(2 if i == 1 else 1)
            outs[i] = self.agents[i].step(reading, partner.state if partner else None)
        plan = None
        com: dict[int, m.ComCmd] = {}
        # The MPC runs one tick behind the agents: each robot's newest state and footsteps
        # from before tick k (k − 1 but after a dropout), tick k's own on the first tick.
        inputs = before if self._before is not None else outs
        self._before = {**before, **outs}
        if len(outs) == 2 and len(inputs) == 2:
            s1, s2 = inputs[1].state, inputs[2].state
            steps1, steps2 = inputs[1].footsteps.steps, inputs[2].footsteps.steps
            stamp = truth.header.stamp
            header = m.Header(stamp=stamp, tick=truth.header.tick, sender="mpc", seq=0)
            if not (steps1 and steps2):  # no plan yet: stand, as the MPC service does
                commands = self.mpc.stand(s1.com, s2.com, stamp)
            else:
                out = self.mpc.step(
                    s1.com,
                    s2.com,
                    steps1,
                    steps2,
                    s1.mass_share + s2.mass_share,
                    stamp,
                    s1.com_vel,
                    s2.com_vel,
                )
                commands = out.commands
                plan = out.plan.to_message(header)
            com = {c.robot: c.to_message(header) for c in commands}
        w.step(
            com,
            {i: o.arm_cmd for i, o in outs.items()},
            {i: list(o.footsteps.steps) for i, o in outs.items()},
        )
        return TickRecord(truth, {i: o.state for i, o in outs.items()}, plan)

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
