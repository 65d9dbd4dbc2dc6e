"""Simulator service: the MuJoCo world on the bus, standing in for the hardware.

``python -m services.simulator [--scenario FILE] [--realtime] [--wait-for-plan] [--viewer]``

Each tick k it publishes ``<root>/sim/clock``, ``<root>/robot/{i}/sensors`` (skipped during a
sensor dropout) and ``<root>/sim/truth``, then collects the commands of tick k —
``<root>/robot/{i}/com_cmd`` from the MPC, ``…/arm_cmd`` and ``…/footsteps`` from each agent —
and steps the physics to k + 1.

- **Lockstep** (default): waits for every command of tick k from every live producer (by
  liveliness token). If a CoM command does not come within ``sim.lockstep_timeout_s`` the
  robots hold still for that tick (the bases' watchdog); an arm command that does not come
  leaves that robot's arms on their last targets, and the robot finishes the step it is in
  and takes no other, while the tick steps on the CoM commands
  (:mod:`services.simulator.timeout`). Either way the reason goes to
  ``<root>/simulator/error``. Before tick 0 it
  waits for the MPC and both agents to be alive, and with ``--wait-for-plan`` for the
  planner's footsteps, so that a run is the same every time. A robot whose agent's token is
  gone finishes the step it is in and takes no other (:meth:`World.end_steps`); once the
  MPC's is gone the bases come to rest on their references (:meth:`World.settle_references`).
- **Bus lost** (lockstep): the simulator advances only while the router is reachable. A
  lost router (:meth:`Service.reachable`) makes every producer's token vanish at once; the
  simulator then holds tick k (no step, no sim time passes), says so on its log, and once
  the router is back waits up to :data:`BUS_RETURN_GRACE_S` for the producers that vanished
  to be back before it waits for tick k's commands again.
- **Real time** (``--realtime``): ticks on the wall clock and uses the latest commands; a
  tick whose commands are not all in by its deadline counts as a deadline miss (in the clock
  message and the status). Status also carries the tick latency (sensors published →
  commands received) p50/p99 in µs.

Faults: ``<root>/cmd/sim/{slip,push,payload,dropout,reset}``, applied between ticks. A
command of a tick ahead of the simulator's, or far behind it, is refused
(:func:`~services.simulator.commands.check_tick`): only ``cmd/sim/reset`` resets the run.
"""

from __future__ import annotations

import argparse
import collections
import queue
import threading
import time
from pathlib import Path

import numpy as np

from common import config as cfg
from common import messages as m
from common.errors import Rejected
from common.runtime import Service
from services.simulator import faults
from services.simulator import timeout as timeout_rule
from services.simulator.commands import check_tick
from services.simulator.sim import SimWorld
from services.simulator.timeout import Missing
from services.simulator.world import World, make_world

PRODUCERS = ("central_mpc", "robot_agent.1", "robot_agent.2")
BUS_RETURN_GRACE_S = 10.0
"""Wall seconds the simulator waits, once the router is back, for the producers whose
tokens vanished with it; past it, it ticks with those that are back."""
BUS_CONFIRM_S = 0.2
"""Wall seconds between a producer's token vanishing and the check of whether the router
went with it (both come from the same closed connection, in no fixed order)."""
FAULTS: dict[str, type[m.Message]] = {
    "slip": m.SlipCmd,
    "push": m.PushCmd,
    "payload": m.PayloadCmd,
    "dropout": m.DropoutCmd,
    "reset": m.ResetCmd,
}


class SimService:
    """Wires a :class:`World` (:func:`make_world`) to the bus: clocking, command collection,
    faults."""

    def __init__(self, svc: Service, realtime: bool, wait_for_plan: bool, viewer: bool) -> None:
        self.svc = svc
        self.world: World = make_world(svc.scenario)
        self.realtime = realtime
        self.wait_for_plan = wait_for_plan
        self.viewer = self._launch_viewer() if viewer else None
        self._cond = threading.Condition()
        self._com: dict[int, m.ComCmd] = {}
        self._arm: dict[int, m.ArmCmd] = {}
        self._steps: dict[int, m.Footsteps] = {}
        self._alive = dict.fromkeys(PRODUCERS, False)
        self._plan_seen = False
        self._settle = False
        """The MPC's token went: settle the bases on their references before the next step."""
        self._steps_lost: set[int] = set()
        """Robots whose agent's token went: end their steps before the next physics step."""
        self._vanished: set[str] = set()
        """Producers whose token went during the current tick (a death, or the bus lost)."""
        self._faults: queue.SimpleQueue[m.Message] = queue.SimpleQueue()
        self.deadline_misses = 0
        self.latencies_us: collections.deque[float] = collections.deque(maxlen=100_000)
        keys = svc.keys
        self.clock_pub = svc.publisher(keys.clock, m.Clock)
        self.truth_pub = svc.publisher(keys.truth, m.Truth)
        self.sensor_pubs = {i: svc.publisher(keys.sensors(i), m.Sensors) for i in (1, 2)}
        for i in (1, 2):
            svc.subscribe(keys.com_cmd(i), m.ComCmd, self.on_com)
            svc.subscribe(keys.arm_cmd(i), m.ArmCmd, self.on_arm)
            svc.subscribe(keys.footsteps(i), m.Footsteps, self.on_footsteps)
        svc.subscribe(keys.planner_footsteps, m.PlannerFootsteps, self.on_plan)
        for name, kind in FAULTS.items():
            svc.subscribe(keys.sim_cmd(name), kind, self.on_fault)
        svc.bus.watch_liveliness(keys.alive("*"), self.on_alive)

    def _launch_viewer(self) -> object:
        """MuJoCo's passive viewer on the world (the cart-table world has one)."""
        if not isinstance(self.world, SimWorld):
            raise SystemExit(f"--viewer: no viewer for {type(self.world).__name__}")
        return self.world.launch_viewer()

    # -- inputs (zenoh threads) --------------------------------------------------------------

    def _check_robot(self, key: str, robot: int) -> None:
        if f"/robot/{robot}/" not in key:
            raise Rejected(f"message for robot {robot} on {key}")

    def on_com(self, key: str, cmd: m.ComCmd) -> None:
        self._check_robot(key, cmd.robot)
        check_tick("com_cmd", cmd.robot, cmd.header.tick, self.world.tick)
        with self._cond:
            self._com[cmd.robot] = cmd
            self._cond.notify_all()

    def on_arm(self, key: str, cmd: m.ArmCmd) -> None:
        self._check_robot(key, cmd.robot)
        check_tick("arm_cmd", cmd.robot, cmd.header.tick, self.world.tick)
        with self._cond:
            self._arm[cmd.robot] = cmd
            self._cond.notify_all()

    def on_footsteps(self, key: str, steps: m.Footsteps) -> None:
        self._check_robot(key, steps.robot)
        with self._cond:
            self._steps[steps.robot] = steps

    def on_plan(self, _key: str, _plan: m.PlannerFootsteps) -> None:
        with self._cond:
            self._plan_seen = True
            self._cond.notify_all()

    def on_fault(self, key: str, fault: m.Message) -> None:
        faults.check(fault, self.svc.scenario.sim)  # Rejected → …/error, nothing changes
        self._faults.put(fault)
        self.svc.log.info("fault queued", key=key)

    def on_alive(self, key: str, alive: bool) -> None:
        name = key.rsplit("/", 1)[-1]
        if name in self._alive:
            with self._cond:
                self._alive[name] = alive
                if not alive:
                    self._vanished.add(name)
                if name == "central_mpc" and not alive:
                    self._com.clear()  # its last commands no longer apply
                    self._settle = True
                if name.startswith("robot_agent.") and not alive:
                    # Its last footsteps run seconds ahead: walked on, they would carry the
                    # feet away from a CoM the MPC holds still.
                    self._steps_lost.add(int(name[-1]))
                self._cond.notify_all()
            self.svc.log.info("peer liveliness", peer=name, alive=alive)

    # -- ticking (main thread) ---------------------------------------------------------------

    def _expected(self, tick: int, sensing: dict[int, bool]) -> list[Missing]:
        """The commands of ``tick`` still missing from live producers."""
        missing: list[Missing] = []
        if self._alive["central_mpc"]:
            missing += [("com_cmd", i) for i in (1, 2) if self._tick_of(self._com.get(i)) < tick]
        for i in (1, 2):
            live = self._alive[f"robot_agent.{i}"] and sensing[i]
            if live and self._tick_of(self._arm.get(i)) < tick:
                missing.append(("arm_cmd", i))
        return missing

    def _wait_commands(self, tick: int, sensing: dict[int, bool], timeout: float) -> bool:
        """Lockstep, under ``_cond``: wait up to ``timeout`` s for tick ``tick``'s commands;
        True if they are in (or the service stops)."""
        return self._cond.wait_for(
            lambda: not self._expected(tick, sensing) or not self.svc.running, timeout
        )

    def _bus_lost(self) -> bool:
        """Under ``_cond``: the router is unreachable. A producer's token gone this tick is
        checked again :data:`BUS_CONFIRM_S` later, since the router's loss may be seen after
        the tokens' loss it causes."""
        if self._vanished:
            end = time.monotonic() + BUS_CONFIRM_S
            while self.svc.reachable() and (left := end - time.monotonic()) > 0:
                self._cond.wait(left)
        return not self.svc.reachable()

    def _hold_for_bus(self, tick: int) -> None:
        """Under ``_cond``: hold tick ``tick`` (no step) until the router is reachable again,
        then up to :data:`BUS_RETURN_GRACE_S` for the producers that vanished to be back."""
        self.svc.log.warning("router unreachable: holding", tick=tick)
        while self.svc.running and not self.svc.reachable():
            self._cond.wait(0.2)
        deadline = time.monotonic() + BUS_RETURN_GRACE_S
        while self.svc.running and time.monotonic() < deadline:
            if all(self._alive[name] for name in self._vanished):
                break
            self._cond.wait(0.2)
        back = [name for name in sorted(self._vanished) if self._alive[name]]
        self.svc.log.warning("router back: resuming", tick=tick, producers_back=",".join(back))

    @staticmethod
    def _tick_of(msg: m.ComCmd | m.ArmCmd | None) -> int:
        return -1 if msg is None else msg.header.tick

    def publish_tick(self) -> dict[int, bool]:
        w = self.world
        stamp, tick = w.time, w.tick
        self.svc.set_time(stamp, tick)
        readings = {i: w.sensors(i, sender=self.svc.name) for i in (1, 2)}
        sensing = {i: readings[i] is not None for i in (1, 2)}
        self.clock_pub.put(
            m.Clock(
                header=self.clock_pub.header(stamp, tick),
                mode="realtime" if self.realtime else "lockstep",
                deadline_misses=self.deadline_misses,
                sensing=[sensing[1], sensing[2]],
            )
        )
        for i, reading in readings.items():
            if reading is not None:
                reading.header = self.sensor_pubs[i].header(stamp, tick)
                self.sensor_pubs[i].put(reading)
        truth = w.truth(sender=self.svc.name)
        truth.header = self.truth_pub.header(stamp, tick)
        self.truth_pub.put(truth)
        return sensing

    def _apply_faults(self) -> None:
        while True:
            try:
                fault = self._faults.get_nowait()
            except queue.Empty:
                return
            try:
                self.world.apply(fault)
            except Rejected as exc:
                self.svc.reject("fault", m.encode(fault), str(exc))
                continue
            self.svc.counters[f"fault.{type(fault).__name__}"] += 1
            self.svc.log.info("fault applied", fault=type(fault).__name__, tick=self.world.tick)

    def wait_to_start(self) -> None:
        """Lockstep: every producer alive (and the plan, if asked) before tick 0."""
        if self.realtime:
            return
        self.svc.log.info("waiting for peers", peers=",".join(PRODUCERS))
        with self._cond:
            while self.svc.running and not (
                all(self._alive.values()) and (self._plan_seen or not self.wait_for_plan)
            ):
                self._cond.wait(0.5)
        self.svc.log.info("starting", mode="lockstep", wait_for_plan=self.wait_for_plan)

    def run(self) -> None:
        self.wait_to_start()
        T = self.world.T
        timeout = self.svc.scenario.sim.lockstep_timeout_s
        next_deadline = time.monotonic() + T
        while self.svc.running:
            self._apply_faults()
            tick = self.world.tick
            t_sent = time.perf_counter()
            sensing = self.publish_tick()
            with self._cond:
                if self.realtime:
                    ready = self._cond.wait_for(
                        lambda t=tick, s=sensing: not self._expected(t, s),
                        max(0.0, next_deadline - time.monotonic()),
                    )
                    if not ready:
                        self.deadline_misses += 1
                else:
                    ready = self._wait_commands(tick, sensing, timeout)
                    if self._bus_lost():
                        self._hold_for_bus(tick)
                        ready = self._wait_commands(tick, sensing, timeout)
                    self._vanished.clear()
                missing = self._expected(tick, sensing)
                timed_out = bool(missing) and not ready and not self.realtime
                if timed_out:
                    self._steps_lost |= timeout_rule.silent_agents(missing)
                for robot in self._steps_lost:
                    self._steps.pop(robot, None)
                    self.world.end_steps(robot)
                self._steps_lost.clear()
                if self._settle:
                    self._settle = False
                    self.world.settle_references()
                com = dict(self._com)
                arm = dict(self._arm)
                steps = {i: list(s.steps) for i, s in self._steps.items()}
            if not missing:
                self.latencies_us.append((time.perf_counter() - t_sent) * 1e6)
            if not self.svc.running:
                break
            if self.realtime:
                self._step(com, arm, steps)
                delay = next_deadline - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                next_deadline += T
            elif timed_out:
                self.svc.reject(
                    self.svc.keys.clock,
                    b"",
                    f"tick {tick}: no {timeout_rule.described(missing)} within {timeout} s; "
                    f"{timeout_rule.consequence(missing)}",
                )
                if timeout_rule.bases_uncommanded(missing):
                    self.world.hold()
                else:
                    self._step(com, arm, steps)
            else:
                self._step(com, arm, steps)
            self.svc.counters["ticks"] += 1
            if self.viewer is not None:
                self.viewer.sync()
        self.update_status()

    def _step(
        self, com: dict[int, m.ComCmd], arm: dict[int, m.ArmCmd], steps: dict[int, list[m.Footstep]]
    ) -> None:
        try:
            self.world.step(com, arm, steps)
        except Rejected as exc:  # a command the world refuses: hold, say why
            self.svc.reject(
                self.svc.keys.clock, b"", f"tick {self.world.tick}: {exc}; holding still"
            )
            self.world.hold()

    def update_status(self) -> None:
        self.svc.counters["deadline_misses"] = self.deadline_misses
        if self.latencies_us:
            lat = np.fromiter(self.latencies_us, float)
            self.svc.counters["latency_p50_us"] = int(np.percentile(lat, 50))
            self.svc.counters["latency_p99_us"] = int(np.percentile(lat, 99))


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    parser = parser or argparse.ArgumentParser(prog="tandem sim", description=__doc__)
    parser.add_argument(
        "--scenario", type=Path, help="scenario file (default: scenarios/default.toml)"
    )
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", action="store_true", help="wait for every command (default)")
    mode.add_argument("--realtime", action="store_true", help="pace ticks on the wall clock")
    parser.add_argument(
        "--wait-for-plan", action="store_true", help="lockstep: start only once a plan is out"
    )
    parser.add_argument("--viewer", action="store_true", help="MuJoCo's passive viewer")
    return parser


def run(args: argparse.Namespace) -> int:
    scenario = cfg.load_scenario(args.scenario)
    with Service("simulator", scenario) as svc:
        service = SimService(svc, args.realtime, args.wait_for_plan, args.viewer)
        svc.start()

        def status_loop() -> None:
            while not svc.wait(1.0):
                service.update_status()

        threading.Thread(target=status_loop, daemon=True).start()
        service.run()
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(build_parser().parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
