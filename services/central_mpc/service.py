"""Central MPC service: both robots' states and footsteps in, each robot's CoM command out.

``python -m services.central_mpc [--scenario FILE]``

Tick k starts when ``<root>/sim/clock`` says k. The MPC runs one tick behind the agents: it
solves :class:`~services.central_mpc.controller.CentralMpc` for tick k on each agent's
``<root>/robot/{i}/state`` and ``…/footsteps`` of tick k − 1, and publishes
``<root>/robot/{1,2}/com_cmd`` and ``<root>/mpc/plan`` of tick k. So its solve runs while the
agents work on tick k (a central PC on a network cannot count on a same-tick round trip
either). The MPC's state is its own prediction (section 6), so the delay only makes a
measured jump (a slip) or a footstep change count one tick later.

- Lockstep (:mod:`common.lockstep`, a downstream receiver): exactly the states and
  footsteps of k − 1 (their newest from before k), never newer ones even if an agent was
  quicker, waiting up to ``sim.lockstep_timeout_s / 2`` of wall time for the state of k − 1
  of every live agent whose sensors were sent at k − 1. On the first tick it handles (start,
  a simulator reset, a restart of the MPC) there is no k − 1: it waits for the states of
  tick k itself.
- Real time: the latest states and footsteps, never a wait.

The safety policy — stand, user hold, fault hold, take-over after a restart — is
:class:`~services.central_mpc.supervisor.Supervisor`'s, the same the in-process composition
(:mod:`common.loop`) runs. A fault hold's reason goes to ``<root>/central_mpc/error`` once
per episode, as a rejection of the culprit robot's state key (of the plan key for a solver
failure); a user stop (``cmd/stop``, which the MPC reads only through the agents' states) is
logged, as no error. An axis solve that DAQP leaves to PIQP
(:class:`~services.central_mpc.axis_mpc.AxisMpc`) counts in the status as
``solver_fallback.<reason>``.
"""

from __future__ import annotations

import argparse
import threading
from pathlib import Path

import numpy as np

from common import config as cfg
from common import lockstep
from common import messages as m
from common.errors import Rejected
from common.runtime import Service
from common.ticks import ByTick
from services.central_mpc.controller import CentralMpc
from services.central_mpc.outputs import ComCommand
from services.central_mpc.supervisor import SafeStop, Supervisor, TickControl


class MpcService:
    """Wires :class:`Supervisor` (a :class:`CentralMpc` and its safety policy) to the bus."""

    def __init__(self, svc: Service) -> None:
        self.svc = svc
        self.supervisor = Supervisor(self._controller(svc.scenario))
        self._cond = threading.Condition()
        self._clock: m.Clock | None = None
        self._states = {i: ByTick[m.RobotState]() for i in (1, 2)}
        self._footsteps = {i: ByTick[list[m.Footstep]]() for i in (1, 2)}
        self._sensing_done: list[bool] = [True, True]
        """Which robots' sensors were sent on the last tick handled."""
        self._alive = {1: False, 2: False}
        self.lockstep = lockstep.Lockstep(own_first=True)
        self._done_clock: m.Clock | None = None
        self._rebuilt: CentralMpc | None = None
        """A controller built for new parameters, taking over on the next tick."""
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

    @property
    def mpc(self) -> CentralMpc:
        return self.supervisor.mpc

    # -- inputs (zenoh threads) --------------------------------------------------------------

    def on_clock(self, _key: str, clock: m.Clock) -> None:
        with self._cond:
            self._clock = clock
            self._cond.notify_all()

    def on_state(self, key: str, state: m.RobotState) -> None:
        if key != self.svc.keys.state(state.robot):
            raise Rejected(f"state of robot {state.robot} published on {key}")
        with self._cond:
            self._states[state.robot].add(state.header.tick, state)
            self._cond.notify_all()

    def on_footsteps(self, key: str, steps: m.Footsteps) -> None:
        if key != self.svc.keys.footsteps(steps.robot):
            raise Rejected(f"footsteps of robot {steps.robot} published on {key}")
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

    def on_param(self, name: str, _value: object) -> None:
        """Build the controller for the new parameters now, so that one that cannot be built
        is refused (the runtime keeps the old scenario); it takes over between ticks."""
        try:
            rebuilt = self._controller(self.svc.scenario)
        except Exception as exc:
            raise Rejected(
                f"parameter {name}: the controller cannot be built with it ({exc!r}); "
                "the running one stays"
            ) from exc
        with self._cond:
            self._rebuilt = rebuilt

    def apply_parameters(self) -> None:
        """New parameters: the controller built for them continues from the old one's state.
        If it cannot, the old controller runs on and the reason goes to ``…/error``."""
        with self._cond:
            rebuilt, self._rebuilt = self._rebuilt, None
        if rebuilt is None:
            return
        try:
            rebuilt.take_state(self.supervisor.mpc)
        except Exception as exc:
            self.svc.reject(
                self.svc.keys.params(self.svc.name),
                b"",
                f"new parameters not applied: the new controller cannot take the running "
                f"one's state ({exc!r}); the running one stays",
            )
            return
        self.supervisor.mpc = rebuilt

    # -- control loop (main thread) ----------------------------------------------------------

    def _basis(self, clock: m.Clock) -> tuple[int | None, list[bool]]:
        """The tick whose states tick ``clock`` solves on (None: real time, the latest), and
        which robots sensed on it (:class:`common.lockstep.Lockstep`)."""
        tick = clock.header.tick
        basis = self.lockstep.basis(tick, realtime=clock.mode == "realtime")
        sensing = self._sensing_done if basis == tick - 1 else clock.sensing
        return basis, list(sensing)

    def _ready(self, basis: int | None, sensing: list[bool]) -> bool:
        """Every state of tick ``basis`` that will come is in (live agents whose sensors
        were sent on that tick)."""
        return all(
            lockstep.arrived(self._states[i], basis, coming=self._alive[i] and sensing[i - 1])
            for i in (1, 2)
        )

    def _inputs(
        self, basis: int | None
    ) -> tuple[dict[int, m.RobotState], dict[int, list[m.Footstep]]]:
        """Each robot's state (if any) and footsteps that a tick with ``basis`` reads."""
        states: dict[int, m.RobotState] = {}
        footsteps: dict[int, list[m.Footstep]] = {}
        for i in (1, 2):
            state = lockstep.read(self._states[i], basis)
            if state is not None:
                states[i] = state
            footsteps[i] = list(lockstep.read(self._footsteps[i], basis) or [])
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
                if tick <= self.lockstep.last:  # the simulator was reset
                    self.svc.log.info("simulator reset", tick=tick)
                    self.supervisor = Supervisor(self._controller(self.svc.scenario))
                basis, sensing = self._basis(clock)
                if basis is not None:
                    self._cond.wait_for(
                        lambda b=basis, s=sensing: self._ready(b, s) or not self.svc.running,
                        timeout,
                    )
                states, footsteps = self._inputs(basis)
                alive = dict(self._alive)
                self._sensing_done = list(clock.sensing)
            self.lockstep.handled(tick)
            self.svc.set_time(clock.header.stamp, tick)
            self.apply_parameters()
            self.control(clock.header.stamp, tick, states, footsteps, alive)

    def control(
        self,
        stamp: float,
        tick: int,
        states: dict[int, m.RobotState],
        footsteps: dict[int, list[m.Footstep]],
        alive: dict[int, bool],
    ) -> TickControl:
        """One tick of the supervisor, published and reported. Never raises mid-run: a
        control error holds, and says why."""
        try:
            out = self.supervisor.tick(stamp, tick, states, footsteps, alive)
            self._publish(stamp, tick, out)
        except Exception as exc:
            self.svc.log.error("control failed", tick=tick, reason=repr(exc))
            out = self.supervisor.fail(stamp, states, exc)
            self._publish(stamp, tick, out)
        return out

    def _publish(self, stamp: float, tick: int, out: TickControl) -> None:
        """The tick's commands and plan on the bus; its report and counts in the status."""
        if out.took_over is not None:
            self.svc.log.info(
                "took over the held CoM references",
                robot1=",".join(f"{v:.4f}" for v in out.took_over[0]),
                robot2=",".join(f"{v:.4f}" for v in out.took_over[1]),
            )
        if out.commands is not None:
            self._put_commands(stamp, tick, out.commands)
        if out.plan is not None:
            self.plan_pub.put(out.plan.to_message(self.plan_pub.header(stamp, tick)))
            self.svc.counters["solves"] += 1
            for axis in (out.plan.sagittal, out.plan.lateral):
                if axis is not None and axis.fallback is not None:  # DAQP refused, PIQP solved
                    self.svc.counters[f"solver_fallback.{axis.fallback}"] += 1
        if out.stop is not None and out.commands is not None:
            self.svc.counters["safe_stop_ticks"] += 1
        if out.report is not None:
            self._report(out.report)
        if out.resumed is not None:
            self.svc.log.info("control resumed", after=out.resumed.reason)

    def _report(self, stop: SafeStop) -> None:
        """A user stop is logged; a fault goes to the error topic, on the culprit's key."""
        if stop.kind == "user":
            self.svc.log.info("holding", reason=stop.reason)
            return
        key = self.svc.keys.mpc_plan if stop.robot is None else self.svc.keys.state(stop.robot)
        self.svc.reject(key, b"", f"safe stop: {stop.reason}")

    def _put_commands(
        self, stamp: float, tick: int, commands: tuple[ComCommand, ComCommand]
    ) -> None:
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
