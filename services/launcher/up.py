"""``tandem up``: the whole deployment as separate OS processes on one machine.

    tandem up [--scenario FILE] [--lockstep|--realtime] [--rerun spawn|serve|save|none]
              [--goal X,Y,YAW] [--exit-on-goal] [--timeout S] [--restart [NAME ...]]

Starts the router, the recorder, the planner, the MPC, both agents and the simulator, each
its own process reaching the others only through the router; waits until each one's
liveliness token is up; prints their logs with a coloured prefix and a progress line
(with the distance to the goal the planner follows, whoever sent it: its
``planner/goal_status``, and ``goal reached`` when it says so);
sends the goal (``--goal``, else the scenario's); stops everything cleanly on Ctrl-C (or
when the goal is reached with ``--exit-on-goal``, or after ``--timeout`` wall seconds).

No service outlives the launcher: if it is killed (even by SIGKILL), Linux sends each
service SIGTERM, and each stops as on Ctrl-C. Every process also appends its log lines to
the run's log file ``<out>/run-YYYYmmdd-HHMMSS.log`` itself (``TANDEM_LOG_FILE``), so they
survive a dead launcher.

Isolation: a router port already in use is refused before anything starts, and a service
whose name is alive on the router refuses to start (:class:`common.runtime.NameInUse`).

Supervision (:mod:`services.launcher.restarts`, :mod:`services.launcher.supervision`): the
router, the planner and the recorder are started again when they die, after a back-off, up
to ``--max-restarts`` times each; the others too if ``--restart`` names them. Otherwise,
if a service dies, the launcher says which one with its last log lines, lets the others run
their safe stop for a moment, stops them (the recorder finishes its file) and exits 1. The
restarts are in the progress line and the summary. At the end it prints
the run's summary from the MCAP (:mod:`services.recorder.analysis`).

The stop (Ctrl-C, SIGTERM, the goal, the timeout or a death) signals a stage's services at
once and waits on one deadline, ``STOP_BUDGET_S`` after the first signal, then kills
what is left; a second Ctrl-C kills at once.

``--secure`` or ``--secrets DIR``: the run is secure (:mod:`common.security.local`).

``--placement FILE``: the processes on the hosts of a placement (the paper's Fig. 2:
``placements/fig2.toml``), each host a network namespace of this machine with its own
router, secure across hosts (:mod:`services.launcher.placed`); the namespaces are deleted
at the end, whatever ends the run.

Why one file of over 400 lines: it is the one sequence of a run (start, watch, stop) and
its command line; what it uses lives beside it (children, restarts, supervision, security).

Exit status: 0 goal reached (or stopped by the user), 1 a service died or failed to start,
2 the timeout passed before the goal was reached.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import signal
import sys
import time
from pathlib import Path

from common import config as cfg
from common import messages as m
from common.bus import DEFAULT_PORT, Bus, BusConfig
from common.geometry import wrap_angle
from common.logs import LOG_FILE_ENV
from common.net import port_open
from common.placement import Placement, PlacementError, load_placement
from common.security import local
from common.security.layout import Secrets
from common.security.placed import check_secrets
from services.launcher import netns, placed
from services.launcher.children import Child, ChildDied, Console
from services.launcher.restarts import is_router, policies
from services.launcher.supervision import restart_due, stop_all
from services.recorder.analysis import analyse


def run_log_path(out: Path) -> Path:
    """A new ``<out>/run-YYYYmmdd-HHMMSS[-n].log``, created empty (never an old run's)."""
    out.mkdir(parents=True, exist_ok=True)
    stem = time.strftime("run-%Y%m%d-%H%M%S")
    for n in range(1000):
        path = out / (f"{stem}.log" if n == 0 else f"{stem}-{n}.log")
        try:
            path.open("x").close()
        except FileExistsError:
            continue
        return path
    raise SystemExit(f"tandem up: no free log file name in {out}")


class Deployment:
    """Starts, watches and stops the processes of one run."""

    def __init__(
        self,
        args: argparse.Namespace,
        scenario_path: Path,
        console: Console | None = None,
        network: placed.Addressing | None = None,
    ) -> None:
        self.args = args
        self.scenario = cfg.load_scenario(scenario_path)
        self.console = console or Console(run_log_path(args.out))
        assert self.console.log_path is not None
        self.log_path = self.console.log_path
        self.placement = load_placement(args.placement) if args.placement else None
        if self.placement is not None and args.on:
            if args.on not in self.placement.hosts:
                raise SystemExit(f"tandem up: --on: no host {args.on!r} in {args.placement}")
            if not args.secrets:
                raise SystemExit("tandem up: --on wants --secrets (`tandem certs --placement`)")
            network = network or placed.RealHosts(self.placement)
            self.secrets: Secrets | None = Secrets(args.secrets)
            _check_secrets(self.secrets, self.placement, network, "make it with `tandem certs"
                           " DIR --placement FILE`", hosts=(args.on,))  # fmt: skip
            self.endpoint = f"tls/127.0.0.1:{self.placement.port}"  # this host's router
        elif self.placement is not None:
            assert isinstance(network, netns.Network), "--placement here: its namespaces"
            if args.secrets:
                self.secrets = Secrets(args.secrets)
                _check_secrets(self.secrets, self.placement, network, "the namespaces' addresses"
                               " change per run: leave --secrets out for a fresh set")  # fmt: skip
            else:
                self.secrets = placed.fresh_secrets(self.placement, network)
            self.endpoint = placed.operator_endpoint(self.placement, network)
        else:
            self.secrets = local.for_run(args)
            scheme = "tls" if self.secrets else "tcp"
            port = DEFAULT_PORT if args.port is None else args.port
            self.endpoint = args.endpoint or f"{scheme}/127.0.0.1:{port}"
        self.root = args.root or os.environ.get("TANDEM_ROOT", "tandem")
        self.env = {
            **{k: v for k, v in os.environ.items() if k != "TANDEM_SECRETS"},
            "TANDEM_ZENOH_CONNECT": self.endpoint,
            "TANDEM_ROOT": self.root,
            "PYTHONUNBUFFERED": "1",
            LOG_FILE_ENV: str(self.log_path.resolve()),
            **local.env(self.secrets),
        }
        self.goal = self._goal()
        sends_goal = self.goal is not None  # by this launcher, or the operator host's
        if self.placement is not None and args.on and args.on != self.placement.operator:
            self.goal = None
        py = [sys.executable, "-m"]
        scen = ["--scenario", str(scenario_path)]
        rerun = ["--rerun", *args.rerun, *["--ros2"] * args.ros2]
        rerun += [f"--split-s={args.split_s}"] if args.split_s else []  # passed through
        rerun += [f"--split-mb={args.split_mb}"] if args.split_mb else []
        sim_mode = ["--realtime"] if args.realtime else []
        services = [
            Child("recorder", [*py, "services.recorder", "--out", str(args.out), *scen, *rerun]),
            Child("planner", [*py, "services.planner", *scen]),
            Child("central_mpc", [*py, "services.central_mpc", *scen]),
            Child("robot_agent.1", [*py, "services.robot_agent", "--robot", "1", *scen]),
            Child("robot_agent.2", [*py, "services.robot_agent", "--robot", "2", *scen]),
            Child(
                "simulator",
                [
                    *py,
                    "services.simulator",
                    *scen,
                    *sim_mode,
                    *(["--wait-for-plan"] if sends_goal and not args.realtime else []),
                ],
            ),
        ]
        if self.placement is not None and network is not None:
            self.children = placed.place(services, self.placement, network)
            if args.on:
                self.children = placed.on_host(self.children, args.on)
        else:
            router = Child("router", [*py, "common.router", "--listen", self.endpoint])
            self.children = [router, *services]
        self.routers = [c for c in self.children if is_router(c.name)]
        policy = policies([c.name for c in self.children], args.restart, args.max_restarts)
        for child in self.children:
            child.policy = policy[child.name]
        self.mcaps: list[Path] = []
        """Every MCAP the recorder opened, in order (a restarted recorder opens a new one)."""
        self.dead: Child | None = None
        self._goal_reached_at: float | None = None
        self._announced: m.GoalStatus | None = None
        """The planner's last ``reached`` status said on the console."""

    def _goal(self) -> tuple[float, float, float] | None:
        if self.args.no_goal:
            return None
        if self.args.goal:
            try:
                x, y, yaw = (float(v) for v in self.args.goal.split(","))
            except ValueError:
                raise SystemExit(
                    f"tandem up: --goal wants X,Y,YAW, got {self.args.goal!r}"
                ) from None
            return (x, y, yaw)
        g = self.scenario.world.goal
        return (g.x, g.y, g.yaw) if g else None

    # -- processes ---------------------------------------------------------------------------

    def start(self, child: Child) -> None:
        child.start(self.env, self._on_line)

    @property
    def mcap(self) -> Path | None:
        """The recorder's latest MCAP (None before it opened one)."""
        return self.mcaps[-1] if self.mcaps else None

    def _on_line(self, child: Child, text: str) -> None:
        if child.name == "recorder":
            found = re.search(r"msg=recording file=(\S+)", text)
            if found:
                self.mcaps.append(Path(found.group(1)))
        if not self.args.quiet or "level=warning" in text or "level=error" in text:
            self.console.line(child.name, text)

    def _wait_port(self, timeout: float) -> None:
        host, port = self.endpoint.split("/", 1)[1].rsplit(":", 1)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if port_open(int(port), host):
                return
            self._check_children()
            time.sleep(0.1)
        raise RuntimeError(f"router did not listen on {self.endpoint}")

    def _check_children(self) -> None:
        try:
            restart_due(self.children, self.start, self.console.own)
        except ChildDied as died:
            self.dead = died.child
            raise

    def restarts(self) -> str:
        """``name=n`` for each service restarted so far ("" if none)."""
        return " ".join(f"{c.name}={c.restarts}" for c in self.children if c.restarts)

    def stop_all(self) -> None:
        """The staged, bounded stop (:func:`services.launcher.supervision.stop_all`)."""
        stop_all(self.children, self.console.own)

    # -- the run -----------------------------------------------------------------------------

    def up(self) -> int:
        say = self.console.own
        host, port = self.endpoint.split("/", 1)[1].rsplit(":", 1)
        if port_open(int(port), host):
            raise PortInUse(
                f"{self.endpoint} is in use (another deployment's router?): refusing to start;"
                " stop it or choose another --port"
            )
        say(f"run log: {self.log_path}")
        for router in self.routers:
            self.start(router)
        self._wait_port(15.0)
        for router in self.routers:
            assert router.popen is not None
            say(f"{router.name} is up (pid {router.popen.pid})")
        say(f"the launcher's router is at {self.endpoint}, key root {self.root!r}")
        if self.secrets is not None:
            say(local.announce(self.secrets, self.endpoint))
        secrets = self.secrets.root if self.secrets else None
        with Bus(BusConfig((self.endpoint,), root=self.root, secrets=secrets), "launcher") as bus:
            self._watch(bus)
            for child in self.children:
                if is_router(child.name):
                    continue
                self.start(child)
                self._wait_alive(bus, child, timeout=self.args.start_timeout)
                assert child.popen is not None
                say(f"{child.name} is up (pid {child.popen.pid})")
            if self.goal is not None:
                time.sleep(0.3)  # the subscriptions of the last service reach the router
                bus.put(bus.keys.goal, m.Goal(x=self.goal[0], y=self.goal[1], yaw=self.goal[2]))
                say(f"goal sent: x={self.goal[0]} y={self.goal[1]} yaw={self.goal[2]}")
            else:
                say("no goal in the scenario: send one with the zenoh CLI (see README)")
            return self._supervise()

    def _wait_alive(self, bus: Bus, child: Child, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        key = bus.keys.alive(child.name)
        while time.monotonic() < deadline:
            self._check_children()
            if bus.alive(key, timeout=0.5):
                return
            time.sleep(0.1)
        raise RuntimeError(f"{child.name} did not come up within {timeout:.0f} s")

    def _watch(self, bus: Bus) -> None:
        """Keep the latest truth and states for the progress line and --exit-on-goal."""
        keys = bus.keys
        self._truth = bus.latest(keys.truth, m.Truth)
        self._states = {i: bus.latest(keys.state(i), m.RobotState) for i in (1, 2)}
        self._goal_status = bus.latest(keys.goal_status, m.GoalStatus)

    def _goal_error(self) -> tuple[float, float] | None:
        truth = self._truth.get()
        if self.goal is None or truth is None:
            return None
        x, y, yaw = truth.table
        return math.hypot(x - self.goal[0], y - self.goal[1]), abs(wrap_angle(yaw - self.goal[2]))

    def _supervise(self) -> int:
        args = self.args
        started = time.monotonic()
        last_print = 0.0
        tol_xy = self.scenario.planner.goal_tolerance_xy
        tol_yaw = self.scenario.planner.goal_tolerance_yaw
        while True:
            self._check_children()
            now = time.monotonic()
            error = self._goal_error()
            self._say_reached()
            if now - last_print >= args.progress_every:
                last_print = now
                self._print_progress(error)
            if args.exit_on_goal and error is not None and self._at_rest(error, tol_xy, tol_yaw):
                self.console.line("launcher", "goal reached")
                return 0
            if args.timeout and now - started > args.timeout:
                self.console.line("launcher", f"timeout of {args.timeout:.0f} s passed")
                return 2
            time.sleep(0.1)

    def _at_rest(self, error: tuple[float, float], tol_xy: float, tol_yaw: float) -> bool:
        """Within the goal tolerance with both agents done walking, for 1 s of sim time."""
        truth = self._truth.get()
        assert truth is not None
        states = [self._states[i].get() for i in (1, 2)]
        resting = all(s is not None and not s.walking for s in states)
        if error[0] <= tol_xy and error[1] <= tol_yaw and resting:
            if self._goal_reached_at is None:
                self._goal_reached_at = truth.header.stamp
            return truth.header.stamp - self._goal_reached_at >= 1.0
        self._goal_reached_at = None
        return False

    def _say_reached(self) -> None:
        """``goal reached`` on the console once per goal the planner says is reached."""
        status = self._goal_status.get()
        if status is not None and status.reached and status is not self._announced:
            self._announced = status
            g = status.goal
            self.console.line(
                "launcher",
                f"goal reached (planner): {g.x:g}, {g.y:g}, {g.yaw:g} within"
                f" {status.distance_m:.3f} m {math.degrees(status.heading_error_rad):.1f}°",
            )

    def _print_progress(self, error: tuple[float, float] | None) -> None:
        truth = self._truth.get()
        if truth is None:
            return
        states = [self._states[i].get() for i in (1, 2)]
        fsm = "/".join("-" if s is None else str(s.fsm_state) for s in states)
        status = self._goal_status.get()
        if status is not None:  # the goal the planner follows, whoever sent it
            error = (status.distance_m, status.heading_error_rad)
        dist = "" if error is None else f"  to goal {error[0]:.2f} m {math.degrees(error[1]):.0f}°"
        if status is not None and status.reached:
            dist += " (reached)"
        restarts = self.restarts()
        self.console.line(
            "launcher",
            f"sim {truth.header.stamp:7.2f} s  tick {truth.header.tick}{dist}  FSM {fsm}"
            + (f"  restarts {restarts}" if restarts else ""),
        )


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    parser = parser or argparse.ArgumentParser(
        prog="tandem up", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--scenario", type=Path, default=cfg.DEFAULT_SCENARIO)
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", action="store_true", help="deterministic lockstep (default)")
    mode.add_argument("--realtime", action="store_true", help="pace on the wall clock")
    parser.add_argument(
        "--rerun",
        nargs="+",
        default=["none"],
        metavar="MODE",
        help="spawn | serve | save FILE | connect URL | none (default none)",
    )
    parser.add_argument("--goal", help="X,Y,YAW (m, m, rad); default: the scenario's goal")
    parser.add_argument("--no-goal", action="store_true", help="send no goal: wait for one")
    parser.add_argument("--exit-on-goal", action="store_true", help="stop once the goal is reached")
    parser.add_argument("--timeout", type=float, default=0.0, help="wall seconds, 0 = none")
    parser.add_argument("--out", type=Path, default=Path("runs"), help="where the MCAP goes")
    parser.add_argument("--split-s", type=float, help="recorder: a new MCAP segment every S s")
    parser.add_argument("--split-mb", type=float, help="recorder: a new segment every MB MiB")
    parser.add_argument("--ros2", action="store_true", help="recorder: ROS 2 channels too")
    parser.add_argument(
        "--port", type=int, help=f"router port on 127.0.0.1 (default {DEFAULT_PORT})"
    )
    parser.add_argument("--endpoint", help="router endpoint (overrides --port)")
    parser.add_argument("--root", help="key root (default tandem)")
    parser.add_argument(
        "--placement",
        type=Path,
        help="run each host of this placement (e.g. placements/fig2.toml) in its own network"
        " namespace (root), secure across hosts",
    )
    parser.add_argument(
        "--on",
        metavar="HOST",
        help="with --placement and --secrets: run only HOST's router and services, on this"
        " machine (real hosts, at the placement's addresses; no namespaces)",
    )
    parser.add_argument("--start-timeout", type=float, default=60.0)
    parser.add_argument(
        "--progress-every", type=float, default=2.0, help="wall s between progress lines"
    )
    parser.add_argument("--quiet", action="store_true", help="only warnings and errors of services")
    parser.add_argument(
        "--restart",
        nargs="*",
        metavar="NAME",
        help="restart these services too when they die (no NAME: every one); the router,"
        " the planner and the recorder always restart",
    )
    parser.add_argument(
        "--max-restarts", type=int, default=5, help="restarts per service (default 5)"
    )
    local.add_arguments(parser)
    return parser


def _check_secrets(
    secrets: Secrets,
    placement: Placement,
    network: placed.Addressing,
    hint: str,
    hosts: tuple[str, ...] | None = None,
) -> None:
    """Refuse a secrets folder whose routers' certificates (of ``hosts``, default all) miss
    their hosts' addresses (the TLS handshakes would fail later, with less said)."""
    try:
        check_secrets(secrets, placement, network.own, hosts)
    except ValueError as exc:
        raise SystemExit(f"tandem up: --secrets {exc}; {hint}") from None


class PortInUse(RuntimeError):
    """The router's port already listens: another deployment's, most likely."""


def conflicting_options(args: argparse.Namespace) -> str | None:
    """Why these options cannot go together, or None: each host of a placement listens
    where the placement says, so an endpoint or port given beside it would be ignored."""
    if args.placement is not None:
        for flag, value in (("--endpoint", args.endpoint), ("--port", args.port)):
            if value is not None:
                return (
                    f"{flag}: a placement's hosts listen where {args.placement} says (its"
                    f" `port`, each host's `address`); leave {flag} out"
                )
    elif args.on:
        return "--on: names a host of a placement; give the placement with --placement FILE"
    return None


def run(args: argparse.Namespace) -> int:
    # Ctrl-C set explicitly: a script's background job (`tandem up &`) starts with SIGINT
    # ignored, and Python keeps an ignored SIGINT ignored.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, lambda *_: _raise_interrupt())  # like Ctrl-C
    refused = conflicting_options(args)
    if refused:
        print(f"tandem up: {refused}", file=sys.stderr)
        return 2
    console = Console(run_log_path(args.out))
    if args.placement is None or args.on:
        return _run(args, console, None)
    try:
        placement = load_placement(args.placement)
        network = placed.open_network(placement, console.own)
    except (PlacementError, netns.NetnsUnavailable, RuntimeError) as exc:
        console.own(f"tandem up: {exc}")
        return 1
    try:
        console.own(
            "placement: "
            + "; ".join(
                f"{network.ns(h)} {','.join(network.own(h))}: {', '.join(host.services)}"
                for h, host in placement.hosts.items()
            )
        )
        return _run(args, console, network)
    finally:
        network.delete()
        console.own(f"network namespaces deleted: {', '.join(map(network.ns, placement.hosts))}")


def _run(args: argparse.Namespace, console: Console, network: netns.Network | None) -> int:
    deployment = Deployment(args, args.scenario, console, network)
    say = deployment.console.own
    status = 0
    try:
        status = deployment.up()
    except KeyboardInterrupt:
        say("Ctrl-C: stopping every service")
    except ChildDied as died:
        status = 1
        say(f"SERVICE DIED: {died}; its last lines:")
        for text in died.child.tail:
            say(f"  | {text}")
        try:
            time.sleep(args.grace)  # let the others run their safe stop, on the record
        except KeyboardInterrupt:
            say("Ctrl-C: stopping every service")
    except PortInUse as exc:
        say(str(exc))
        return 1
    except RuntimeError as exc:
        status = 1
        say(f"start-up failed: {exc}")
    finally:
        deployment.stop_all()
        local.finish(deployment.secrets, args)
    say(
        "exit status: "
        + ", ".join(
            f"{c.name}={c.popen.returncode}" for c in deployment.children if c.popen is not None
        )
    )
    restarts = deployment.restarts()
    if deployment.mcap is not None and deployment.mcap.exists():
        report = analyse(deployment.mcap)
        say("summary:")
        for text in report.lines():
            say(f"  {text}")
        say(f"  restarts: {restarts or 'none'}")
        for earlier in deployment.mcaps[:-1]:
            say(f"  earlier MCAP (the recorder restarted): {earlier}")
        say(f"  MCAP: {deployment.mcap}")
        if status == 0 and deployment.goal is not None and args.exit_on_goal:
            sc = deployment.scenario.planner
            if not report.reached(sc.goal_tolerance_xy, sc.goal_tolerance_yaw):
                status = 2
    elif restarts:
        say(f"restarts: {restarts}")
    if deployment.dead is not None:
        say(f"dead service: {deployment.dead.name}")
    return status


def _raise_interrupt() -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    parser.add_argument("--grace", type=float, default=3.0, help=argparse.SUPPRESS)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
