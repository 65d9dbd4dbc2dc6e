"""Central MPC service: both robots' states and footsteps in, each robot's CoM command out.

``python -m services.central_mpc [--scenario FILE]``

Tick k starts when ``<root>/sim/clock`` says k. The MPC runs one tick behind the agents: it
solves :class:`~services.central_mpc.controller.CentralMpc` for tick k on each agent's
``<root>/robot/{i}/state`` and ``…/footsteps`` of tick k − 1, and publishes
``<root>/robot/{1,2}/com_cmd`` and ``<root>/mpc/plan`` of tick k. So its solve runs while the
agents work on tick k, instead of after them (a central PC on a network could not count on a
same-tick round trip either). The MPC's state is its own prediction (section 6), so the
delay only makes a measured jump (a slip) or a footstep change count one tick later.

- Lockstep: exactly the states and footsteps of k − 1 (their newest from before k), never
  newer ones even if an agent was quicker, waiting up to ``sim.lockstep_timeout_s / 2`` of
  wall time for the state of k − 1 of every live agent whose sensors were sent at k − 1. On
  the first tick it handles (start, a simulator reset, a restart of the MPC) there is no
  k − 1: it waits for the states of tick k itself.
- Real time: the latest states and footsteps, never a wait.

Safe stop (hold the CoMs where the MPC's state has them, zero velocity, ``safe_stop`` set):
a robot silent for more than ``mpc.stale_ticks`` ticks, or its agent's liveliness token
gone, or a failed solve. The reason goes to ``<root>/central_mpc/error`` once per episode;
control resumes when the inputs return, from where the pair was held (the state is kept).
A restarted MPC process continues from the CoM references the robots' bases hold (the last
commands of the one before, ``RobotState.com_reference``), not from the drifted odometry.
A user stop (``cmd/stop``) holds the same way, without an error, on the tick the agents
hold: from the tick after either agent's state has ``stop_requested`` set (the MPC reads no
``cmd/stop`` itself, so it cannot hold a tick before or after them).
"""

from __future__ import annotations

import argparse
import threading
from pathlib import Path

import numpy as np

from common import config as cfg
from common import messages as m
from common.runtime import Service
from common.ticks import ByTick
from services.central_mpc.controller import CentralMpc, ComCommand


class MpcService:
    """Wires :class:`CentralMpc` to the bus, with staleness and liveliness safety."""

    def __init__(self, svc: Service) -> None:
        self.svc = svc
        s = svc.scenario
        self.mpc = self._controller(s)
        self._cond = threading.Condition()
        self._clock: m.Clock | None = None
        self._states = {i: ByTick[m.RobotState]() for i in (1, 2)}
        self._footsteps = {i: ByTick[list[m.Footstep]]() for i in (1, 2)}
        self._sensing_done: list[bool] = [True, True]
        """Which robots' sensors were sent on the last tick handled."""
        self._alive = {1: False, 2: False}
        self._last_done = -1
        self._done_clock: m.Clock | None = None
        self._held: tuple[ComCommand, ComCommand] | None = None
        self._stop_reason = ""
        self._rebuild = False
        keys = svc.keys
        self.cmd_pubs = {i: svc.publisher(keys.com_cmd(i), m.ComCmd) for i in (1, 2)}
        self.plan_pub = svc.publisher(keys.mpc_plan, m.MpcPlan)
        svc.subscribe(keys.clock, m.Clock, self.on_clock)
        for i in (1, 2):
            svc.subscribe(keys.state(i), m.RobotState, self.on_state)
            svc.subscribe(keys.footsteps(i), m.Footsteps, self.on_footsteps)
        svc.bus.watch_liveliness(keys.alive("*"), self.on_alive)

    @staticmethod
    def _controller(s: cfg.Scenario) -> CentralMpc:
        return CentralMpc(s.model, s.mpc, s.gait)

    # -- inputs (zenoh threads) --------------------------------------------------------------

    def on_clock(self, _key: str, clock: m.Clock) -> None:
        with self._cond:
            self._clock = clock
            self._cond.notify_all()

    def on_state(self, key: str, state: m.RobotState) -> None:
        if key != self.svc.keys.state(state.robot):
            raise ValueError(f"state of robot {state.robot} published on {key}")
        with self._cond:
            self._states[state.robot].add(state.header.tick, state)
            self._cond.notify_all()

    def on_footsteps(self, key: str, steps: m.Footsteps) -> None:
        if key != self.svc.keys.footsteps(steps.robot):
            raise ValueError(f"footsteps of robot {steps.robot} published on {key}")
        with self._cond:
            self._footsteps[steps.robot].add(steps.header.tick, list(steps.steps))

    def on_alive(self, key: str, alive: bool) -> None:
        name = key.rsplit("/", 1)[-1]
        if name not in ("robot_agent.1", "robot_agent.2"):
            return
        robot = int(name[-1])
        with self._cond:
            self._alive[robot] = alive
            self._cond.notify_all()
        self.svc.log.info("agent liveliness", robot=robot, alive=alive)

    def on_param(self, _name: str, _value: object) -> None:
        self._rebuild = True  # applied between ticks, on the control thread

    def apply_parameters(self) -> None:
        """New parameters: a new controller that continues from the old one's state."""
        self._rebuild = False
        rebuilt = self._controller(self.svc.scenario)
        rebuilt.take_state(self.mpc)
        self.mpc = rebuilt

    # -- control loop (main thread) ----------------------------------------------------------

    def _ready(self, basis: int, sensing: list[bool]) -> bool:
        """Every state of tick ``basis`` that will come is in (live agents whose sensors
        were sent on that tick)."""
        return all(
            not self._alive[i] or not sensing[i - 1] or basis in self._states[i] for i in (1, 2)
        )

    def _basis(self, clock: m.Clock) -> tuple[int | None, list[bool]]:
        """The tick whose states tick ``clock`` solves on, and who sensed on it (None: real
        time, the latest). Lockstep: k − 1, or k itself when k − 1 was not handled here."""
        if clock.mode == "realtime":
            return None, clock.sensing
        tick = clock.header.tick
        if tick > 0 and tick - 1 == self._last_done:
            return tick - 1, self._sensing_done
        return tick, clock.sensing

    def _inputs(
        self, basis: int | None
    ) -> tuple[dict[int, m.RobotState], dict[int, list[m.Footstep]]]:
        """Each robot's newest state and footsteps of a tick ≤ ``basis`` (None: the latest)."""
        states: dict[int, m.RobotState] = {}
        footsteps: dict[int, list[m.Footstep]] = {}
        for i in (1, 2):
            if basis is None:
                state, steps = self._states[i].newest(), self._footsteps[i].newest()
            else:
                state = self._states[i].at_or_before(basis)
                steps = self._footsteps[i].at_or_before(basis)
            if state is not None:
                states[i] = state
            footsteps[i] = list(steps or [])
        return states, footsteps

    def run(self) -> None:
        timeout = self.svc.scenario.sim.lockstep_timeout_s / 2
        while self.svc.running:
            with self._cond:
                if not self._cond.wait_for(
                    lambda: self._clock is not None and self._clock is not self._done_clock,
                    timeout=0.2,
                ):
                    continue
                clock = self._clock
                assert clock is not None
                self._done_clock = clock
                tick = clock.header.tick
                if tick <= self._last_done:  # the simulator was reset
                    self.svc.log.info("simulator reset", tick=tick)
                    self.mpc = self._controller(self.svc.scenario)
                    self._held = None  # a hold point of the last run
                basis, sensing = self._basis(clock)
                if basis is not None:
                    self._cond.wait_for(
                        lambda b=basis, s=sensing: self._ready(b, s) or not self.svc.running,
                        timeout,
                    )
                states, footsteps = self._inputs(basis)
                alive = dict(self._alive)
                self._sensing_done = list(clock.sensing)
            self._last_done = tick
            self.svc.set_time(clock.header.stamp, tick)
            if self._rebuild:
                self.apply_parameters()
            try:
                self.control(clock.header.stamp, tick, states, footsteps, alive)
            except Exception as exc:  # never die mid-run: hold, and say why
                self.svc.log.error("control failed", tick=tick, reason=repr(exc))
                self._safe_stop(clock.header.stamp, tick, states, f"control failed: {exc!r}")

    def control(
        self,
        stamp: float,
        tick: int,
        states: dict[int, m.RobotState],
        footsteps: dict[int, list[m.Footstep]],
        alive: dict[int, bool],
    ) -> None:
        reason = self._unsafe(tick, states, alive)
        self._take_over(states)
        # A user stop holds on the tick the agents hold: from the tick after either agent's
        # state says it was asked for one (RobotState.stop_requested; the states are k − 1's).
        user_stop = next((s.stop_requested for s in states.values() if s.stop_requested), "")
        if reason is None and not (footsteps[1] and footsteps[2]):
            self._stand(stamp, tick, states)  # no plan yet: stand where we are
            return
        if reason is None and not user_stop:
            s1, s2 = states[1], states[2]
            mass = s1.mass_share + s2.mass_share
            out = self.mpc.step(
                s1.com, s2.com, footsteps[1], footsteps[2], mass, stamp, s1.com_vel, s2.com_vel
            )
            self._held = None
            if out.plan.safe_stop:
                reason = f"solver failed on tick {tick}: {out.plan.status}"
            else:
                self._publish(stamp, tick, out.commands)
                self.plan_pub.put(out.plan.to_message(self.plan_pub.header(stamp, tick)))
                if self._stop_reason:
                    self.svc.log.info("control resumed", after=self._stop_reason)
                    self._stop_reason = ""
                self.svc.counters["solves"] += 1
                return
        if reason is None:
            self._safe_stop(stamp, tick, states, user_stop, user=True)
        else:
            self._safe_stop(stamp, tick, states, reason)

    def _take_over(self, states: dict[int, m.RobotState]) -> None:
        """A fresh controller (this process just started) with robots whose bases already
        hold CoM references (an MPC before this one commanded them): continue from those
        references, not from the drifted odometry (:meth:`CentralMpc.start_from_references`).
        At a run's start the bases hold none yet, and the first readings start the state."""
        if self.mpc.has_state or len(states) < 2:
            return
        refs = [states[i].com_reference for i in (1, 2)]
        if refs[0] is None or refs[1] is None:
            return
        self.mpc.start_from_references(refs, [states[i].com for i in (1, 2)])
        self.svc.log.info(
            "took over the held CoM references",
            robot1=",".join(f"{v:.4f}" for v in refs[0]),
            robot2=",".join(f"{v:.4f}" for v in refs[1]),
        )

    def _unsafe(
        self, tick: int, states: dict[int, m.RobotState], alive: dict[int, bool]
    ) -> str | None:
        for i in (1, 2):
            if not alive[i]:
                return f"robot_agent.{i} liveliness lost"
            if i not in states:
                return f"no state from robot {i} yet"
            silent = tick - 1 - states[i].header.tick  # one tick behind is on time
            if silent > self.svc.scenario.mpc.stale_ticks:
                return f"robot {i} silent for {silent} ticks"
        return None

    def _hold(
        self, stamp: float, tick: int, states: dict[int, m.RobotState], *, user: bool
    ) -> bool:
        """Safe stop: bring both CoMs to rest from where the MPC's state has them, along its
        critically damped stop (:meth:`CentralMpc.hold`, one tick per call); False if nothing
        is known yet.

        The MPC keeps its state through a hold, so control resumes from where the robots
        were held. Resetting it made the resume start from fresh odometry readings, and
        each robot's odometry drifts its own way (2.5 cm after 60 s of walking): a stop and
        resume mid-walk stepped the commanded CoMs 6 cm closer together. A user stop (both
        states are in) feeds the readings to the state's drift estimate, as a stand does. A
        fault hold (a reading may be missing or stale) runs on the state alone, or latches
        the first reading before there is one. Re-reading the (drifting) odometry every tick
        would make the robots chase their own estimate.
        """
        if user:
            self._held = self.mpc.stand(states[1].com, states[2].com, stamp, safe_stop=True)
        elif self.mpc.has_state:
            self._held = self.mpc.hold()
        elif self._held is None:
            com = {i: states[i].com[:2] if i in states else None for i in (1, 2)}
            try:
                self._held = self.mpc.hold(None, com[1], com[2])
            except ValueError:
                return False
        self._publish(stamp, tick, self._held)
        return True

    def _stand(self, stamp: float, tick: int, states: dict[int, m.RobotState]) -> None:
        """No footsteps to walk (no plan yet, or the plan is done): come to rest and stand
        where the MPC's state says, keeping that state for the next walk
        (:meth:`CentralMpc.stand`)."""
        self._held = None
        self._publish(stamp, tick, self.mpc.stand(states[1].com, states[2].com, stamp))

    def _safe_stop(
        self,
        stamp: float,
        tick: int,
        states: dict[int, m.RobotState],
        reason: str,
        *,
        user: bool = False,
    ) -> None:
        """Hold with ``safe_stop`` set; say why once per episode (a user stop is no error)."""
        if not self._hold(stamp, tick, states, user=user):
            return
        self.svc.counters["safe_stop_ticks"] += 1
        if reason != self._stop_reason:
            self._stop_reason = reason
            if user:
                self.svc.log.info("holding", reason=reason)
            else:
                self.svc.reject(self._culprit(reason), b"", f"safe stop: {reason}")

    def _culprit(self, reason: str) -> str:
        """The key whose input caused a safe stop (the plan key for a solver failure)."""
        for i in (1, 2):
            if f"robot {i}" in reason or f"robot_agent.{i}" in reason:
                return self.svc.keys.state(i)
        return self.svc.keys.mpc_plan

    def _publish(self, stamp: float, tick: int, commands: tuple[ComCommand, ComCommand]) -> None:
        for cmd in commands:
            pub = self.cmd_pubs[cmd.robot]
            msg = cmd.to_message(pub.header(stamp, tick))
            if not np.all(np.isfinite(msg.com + msg.com_vel + msg.com_acc)):
                raise ValueError(f"non-finite CoM command for robot {cmd.robot}")
            pub.put(msg)


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    parser = parser or argparse.ArgumentParser(prog="tandem mpc", description=__doc__)
    parser.add_argument(
        "--scenario", type=Path, help="scenario file (default: scenarios/default.toml)"
    )
    return parser


def run(args: argparse.Namespace) -> int:
    scenario = cfg.load_scenario(args.scenario)
    with Service("central_mpc", scenario) as svc:
        service = MpcService(svc)
        svc.on_param = service.on_param
        svc.start()
        service.run()
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(build_parser().parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
