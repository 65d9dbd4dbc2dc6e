"""Robot agent service: one process per robot (``--robot 1|2``), the embedded side of Fig. 2.

``python -m services.robot_agent --robot 1 [--scenario FILE]``

Reads only its own ``<root>/robot/{i}/sensors`` (never the simulator's truth), its partner's
``<root>/robot/{j}/state`` and the planner's ``<root>/planner/footsteps``. For each sensor
message of tick k it runs :class:`~services.robot_agent.agent.RobotAgent` and publishes, in
this order on one session, ``…/footsteps`` (when they changed, or
``fsm.footsteps_republish_s`` after the last time), ``…/arm_cmd`` and ``…/state`` of tick k.
Receivers keep the latest footsteps; since they come first on the session, the simulator and
the MPC have tick k's footsteps when its arm command or state arrives.

Determinism in lockstep (:mod:`common.lockstep`, a peer receiver): tick k uses the
partner's state of tick k − 1 — never a later one, even if the partner was quicker — waiting
for it up to ``sim.lockstep_timeout_s / 2`` while the partner's liveliness token is up (if its
sensors were not sent at k − 1, its newest state from before k). In real time (the clock says
so) it takes the partner's latest state and never waits. A partner whose token is gone, or
who stays silent, is treated as absent: the agent stops walking with both feet down
(:mod:`services.robot_agent.schedule`), holds its arms and says why in its state's
``reason``. The central MPC's token gone (after it was up) stops the pair as a user stop
does, until the token is back (:meth:`RobotAgent.central_mpc_gone`).
``<root>/cmd/stop`` and ``…/resume`` stop and resume walking, both agents on the same tick
(``RobotState.stop_requested``, :meth:`RobotAgent.step`).
"""

from __future__ import annotations

import argparse
import threading
from pathlib import Path

from common import config as cfg
from common import lockstep
from common import messages as m
from common.errors import Rejected
from common.runtime import Service
from common.ticks import ByTick
from services.robot_agent.agent import RobotAgent


class AgentService:
    """Wires :class:`RobotAgent` to the bus."""

    def __init__(self, svc: Service, robot: int) -> None:
        self.svc = svc
        self.robot = robot
        self.partner = 2 if robot == 1 else 1
        self.agent = RobotAgent(robot, svc.scenario)
        self._cond = threading.Condition()
        self._sensors: m.Sensors | None = None
        self._partner_states: ByTick[m.RobotState] = ByTick()
        """The partner's recent states by tick, of its current run (lockstep reads tick k − 1
        exactly; real time the newest)."""
        self._partner_alive = False
        self.lockstep = lockstep.Lockstep(own_first=False)
        self._done_msg: m.Sensors | None = None
        self._reason = ""
        keys = svc.keys
        self.steps_pub = svc.publisher(keys.footsteps(robot), m.Footsteps)
        self.arm_pub = svc.publisher(keys.arm_cmd(robot), m.ArmCmd)
        self.state_pub = svc.publisher(keys.state(robot), m.RobotState)
        self._partner_sensing: dict[int, bool] = {}
        self._realtime = False
        self._steps_sent: tuple[m.Footsteps, float] | None = None
        """Last footsteps published, and the sim time they went out, s."""
        svc.subscribe(keys.clock, m.Clock, self.on_clock)
        svc.subscribe(keys.sensors(robot), m.Sensors, self.on_sensors)
        svc.subscribe(keys.state(self.partner), m.RobotState, self.on_partner)
        svc.subscribe(keys.planner_footsteps, m.PlannerFootsteps, self.on_plan)
        svc.subscribe(keys.stop, m.Stop, lambda _k, s: self.agent.stop(f"stop command: {s.reason}"))
        svc.subscribe(keys.resume, m.Resume, lambda _k, _r: self.agent.resume())
        svc.bus.watch_liveliness(keys.alive(f"robot_agent.{self.partner}"), self.on_partner_alive)
        self._mpc_seen = False
        svc.bus.watch_liveliness(keys.alive("central_mpc"), self.on_mpc_alive)

    # -- inputs (zenoh threads) --------------------------------------------------------------

    def on_clock(self, _key: str, clock: m.Clock) -> None:
        with self._cond:
            self._realtime = clock.mode == "realtime"
            self._partner_sensing[clock.header.tick] = clock.sensing[self.partner - 1]
            self._partner_sensing.pop(clock.header.tick - 3, None)

    def on_sensors(self, _key: str, sensors: m.Sensors) -> None:
        if sensors.robot != self.robot:
            raise Rejected(f"sensors of robot {sensors.robot} on robot {self.robot}'s key")
        with self._cond:
            self._sensors = sensors
            self._cond.notify_all()

    def on_partner(self, _key: str, state: m.RobotState) -> None:
        if state.robot != self.partner:
            raise Rejected(f"state of robot {state.robot} on robot {self.partner}'s key")
        with self._cond:
            self._partner_states.add(state.header.tick, state)
            self._cond.notify_all()

    def on_partner_alive(self, _key: str, alive: bool) -> None:
        with self._cond:
            self._partner_alive = alive
            self._cond.notify_all()
        self.svc.log.info("partner liveliness", partner=self.partner, alive=alive)

    def on_mpc_alive(self, _key: str, alive: bool) -> None:
        """The central MPC's token: once it has been seen, its loss stops the pair
        (:meth:`RobotAgent.central_mpc_gone`) until it is back. Before it is first seen the
        simulator does not tick in lockstep, and stopping then would only race the start."""
        with self._cond:
            if alive:
                self._mpc_seen = True
                self.agent.central_mpc_back()
            elif self._mpc_seen:
                self.agent.central_mpc_gone()
        self.svc.log.info("central MPC liveliness", alive=alive)

    def on_plan(self, _key: str, plan: m.PlannerFootsteps) -> None:
        mine = next((r for r in plan.robots if r.robot == self.robot), None)
        if mine is None:
            raise Rejected(f"a plan without footsteps for robot {self.robot}")
        with self._cond:
            self.agent.receive_plan(mine.steps, plan.header.stamp)
        self.svc.log.info("footsteps received", steps=len(mine.steps), stamp=plan.header.stamp)

    def on_param(self, _name: str, _value: object) -> None:
        with self._cond:
            self.agent.update_config(self.svc.scenario)

    # -- control loop (main thread) ----------------------------------------------------------

    def restart_agent(self, tick: int) -> None:
        """A fresh agent for the simulator's new run (it was reset to ``tick``).

        A user stop still holds: a reset is not a resume; so does a stop for a central MPC
        that is gone. A plan received but not yet in effect is kept (it may have been made for
        the new run, and reached this agent before the new run's first sensors did).
        """
        self.svc.log.info("simulator reset", tick=tick)
        old = self.agent
        self.agent = RobotAgent(self.robot, self.svc.scenario)
        if old.stop_wanted:
            self.agent.stop(old.stop_wanted)
        if old.mpc_gone:
            self.agent.central_mpc_gone(old.mpc_gone)
        pending = old.pending_plan
        if pending is not None:
            self.agent.receive_plan(*pending)

    def _partner_ready(self, tick: int) -> bool:
        """Partner's state of tick − 1 is in, or none will come (gone, or its sensors
        dropped); real time never waits."""
        basis = self.lockstep.basis(tick, realtime=self._realtime)
        coming = self._partner_alive and self._partner_sensing.get(tick - 1, True)
        return lockstep.arrived(self._partner_states, basis, coming=coming)

    def _partner_for(self, tick: int) -> m.RobotState | None:
        """The partner state tick ``tick`` uses: lockstep, the newest from before ``tick``
        (k − 1 once :meth:`_partner_ready`); real time, the latest; None while it is gone."""
        if not self._partner_alive:
            return None
        basis = self.lockstep.basis(tick, realtime=self._realtime)
        return lockstep.read(self._partner_states, basis)

    def run(self) -> None:
        timeout = self.svc.scenario.sim.lockstep_timeout_s / 2
        while self.svc.running:
            with self._cond:
                if not self._cond.wait_for(
                    lambda: self._sensors is not None and self._sensors is not self._done_msg,
                    timeout=0.2,
                ):
                    continue
                sensors = self._sensors
                assert sensors is not None
                tick = sensors.header.tick
                if tick < self.lockstep.last:  # the simulator was reset
                    self.restart_agent(tick)
                self._cond.wait_for(lambda t=tick: self._partner_ready(t), timeout)
                partner = self._partner_for(tick)
                self.lockstep.handled(tick)
                self._done_msg = sensors
                out = self.agent.step(sensors, partner)
            stamp = sensors.header.stamp
            self.svc.set_time(stamp, tick)
            out.arm_cmd.header = self.arm_pub.header(stamp, tick)
            out.state.header = self.state_pub.header(stamp, tick)
            if self._footsteps_due(out.footsteps, stamp):
                out.footsteps.header = self.steps_pub.header(stamp, tick)  # seq: sent ones only
                self.steps_pub.put(out.footsteps)
                self._steps_sent = (out.footsteps, stamp)
            self.arm_pub.put(out.arm_cmd)
            self.state_pub.put(out.state)
            self.svc.counters["ticks"] += 1
            if out.state.reason != self._reason:
                self._reason = out.state.reason
                self.svc.log.info("walking state", walking=out.state.walking, reason=self._reason)

    def _footsteps_due(self, steps: m.Footsteps, stamp: float) -> bool:
        """Footsteps changed since last sent, or were sent ``footsteps_republish_s`` ago."""
        if self._steps_sent is None:
            return True
        last, sent_at = self._steps_sent
        if stamp - sent_at >= self.svc.scenario.fsm.footsteps_republish_s or stamp < sent_at:
            return True
        return (steps.steps, steps.fsm_state, steps.modified) != (
            last.steps,
            last.fsm_state,
            last.modified,
        )


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    parser = parser or argparse.ArgumentParser(prog="tandem agent", description=__doc__)
    parser.add_argument("--robot", type=int, choices=(1, 2), required=True)
    parser.add_argument(
        "--scenario", type=Path, help="scenario file (default: scenarios/default.toml)"
    )
    return parser


def run(args: argparse.Namespace) -> int:
    scenario = cfg.load_scenario(args.scenario)
    with Service(f"robot_agent.{args.robot}", scenario) as svc:
        service = AgentService(svc, args.robot)
        svc.on_param = service.on_param
        svc.start()
        service.run()
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(build_parser().parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
