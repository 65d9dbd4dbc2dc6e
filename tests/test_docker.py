"""The Docker deployment end to end: build, ``compose up``, a goal from the host, ``down``, MCAP.

Builds the registry-free base and ``tandem:latest`` with ``docker/build.sh``, starts
docker-compose.yml (the paper's Fig. 2, ``placements/compose.toml``: a Docker network per
host, a router per host) under its own project name with a temporary runs directory, waits
for every container, checks the layout is real (each container on exactly its placement's
networks, only routers on more than one; a service reaches the routers of its own network
only, by name and by address), waits for every service's liveliness token (seen from the
host through the central router published on 127.0.0.1:7447, with the real ``zenoh`` CLI as
the operator: compose is secure, with secrets the test makes with ``tandem certs
--placement``), sends the scenario's goal with the CLI, waits for the table to reach it
(``tandem/sim/truth`` read from the host), stops the deployment with SIGTERM and reads the
recorder's MCAP back.

Environment: ``TANDEM_DOCKER_GOAL_TIMEOUT`` (wall seconds for the goal, default 1800).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import socket
import subprocess
import tempfile
import threading
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from common import config as cfg
from common import messages as m
from common.bus import Bus, BusConfig
from common.geometry import wrap_angle
from common.keys import OPERATOR
from common.placement import COMPOSE, load_placement
from common.security import command
from common.security.placed import OPERATOR_HOST
from services.recorder.reading import read_run
from tests.conftest import ROOT, ZENOH_CLI, free_port
from tests.test_compose import expected_networks

pytestmark = [pytest.mark.docker, pytest.mark.timeout(4 * 3600)]

ENDPOINT = "tls/127.0.0.1:7447"
SECRETS = Path(tempfile.mkdtemp(prefix="tandem-docker-")) / "secrets"
"""Compose's secrets (``tandem certs … --placement placements/compose.toml``), made by the
test, never kept."""
SERVICES = ("recorder", "planner", "central_mpc", "robot_agent.1", "robot_agent.2", "simulator")
PLACEMENT = load_placement(COMPOSE)
NETWORKS = expected_networks(PLACEMENT)
"""Compose service → the networks it is on (routers: their host's and their uplinks')."""
CONTAINERS = tuple(NETWORKS)
ROUTERS = tuple(c for c in CONTAINERS if c.startswith("router-"))
PROBE = """
import json, socket, sys, threading
from concurrent.futures import ThreadPoolExecutor

port = int(sys.argv[1])

def resolve(address):
    found = []
    def lookup():
        try:
            found.append(socket.getaddrinfo(address, port, socket.AF_INET, socket.SOCK_STREAM))
        except OSError:
            found.append([])
    thread = threading.Thread(target=lookup, daemon=True)
    thread.start()
    thread.join(3.0)
    return found[0] if found else []

def probe(address):
    found = resolve(address)
    if not found:
        return "unresolved"
    try:
        socket.create_connection(found[0][4], 2).close()
        return "reached"
    except OSError as exc:
        return type(exc).__name__

addresses = sys.argv[2:]
with ThreadPoolExecutor(len(addresses)) as pool:
    print(json.dumps(dict(zip(addresses, pool.map(probe, addresses)))), flush=True)
"""
"""Run in a container: each address given (a name or an IP) at the port, reached or why not
("unresolved": no address within 3 s; on an internal network Docker's DNS, asking no one
outside, answers a name it does not know only after 10 s)."""
GOAL_TIMEOUT = float(os.environ.get("TANDEM_DOCKER_GOAL_TIMEOUT", "1800"))


def _ok(*argv: str) -> bool:
    try:
        return subprocess.run(argv, capture_output=True, timeout=60).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


def _compose_cmd() -> list[str] | None:
    if _ok("docker", "compose", "version"):
        return ["docker", "compose"]
    if shutil.which("docker-compose") and _ok("docker-compose", "version"):
        return ["docker-compose"]
    return None


def _port_busy(port: int) -> bool:
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return True
    return False


def _log(text: str) -> None:
    print(f"[test_docker {time.strftime('%H:%M:%S')}] {text}", flush=True)


@pytest.fixture(scope="module")
def compose() -> list[str]:
    if not _ok("docker", "info"):
        pytest.skip("no Docker engine (`docker info` fails)")
    cmd = _compose_cmd()
    if cmd is None:
        pytest.skip("neither `docker compose` nor `docker-compose` is installed")
    if not Path(ZENOH_CLI).exists():
        pytest.skip(f"the zenoh CLI is not installed at {ZENOH_CLI} (pip install zenoh-cli)")
    if _port_busy(7447):
        pytest.skip("port 7447 on 127.0.0.1 is in use (a router or `tandem up` is running?)")
    if not _ok("docker", "image", "inspect", "tandem-base:bookworm") and os.geteuid() != 0:
        pytest.skip("tandem-base:bookworm is missing and debootstrap needs root")
    return cmd


def _zenoh(*args: str, timeout: float = 30.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [ZENOH_CLI, "--config", str(SECRETS / "operator.json5"), "--mode", "client", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _alive_now() -> set[str]:
    try:
        out = _zenoh("liveliness", "get", "-k", "tandem/alive/**", "-t", "3").stdout
    except subprocess.TimeoutExpired:
        return set()
    return {name for name in SERVICES if f"tandem/alive/{name}" in out}


def test_compose_up_reaches_goal_and_records(compose: list[str], tmp_path: Path) -> None:
    scenario = cfg.load_scenario(cfg.DEFAULT_SCENARIO)
    goal = scenario.world.goal
    assert goal is not None, "the default scenario has a goal"
    tol_xy = scenario.planner.goal_tolerance_xy
    tol_yaw = scenario.planner.goal_tolerance_yaw

    t0 = time.monotonic()
    build = subprocess.run(
        [str(ROOT / "docker" / "build.sh")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=3 * 3600,
    )
    (tmp_path / "build.log").write_text(build.stdout + build.stderr)
    output = build.stdout + build.stderr
    assert build.returncode == 0, f"docker/build.sh failed:\n{output[-4000:]}"
    _log(f"images built in {time.monotonic() - t0:.0f} s")

    runs = tmp_path / "runs"
    runs.mkdir()
    assert command.main([str(SECRETS), "--placement", str(COMPOSE), "--endpoint", ENDPOINT]) == 0
    project = f"tandemtest{uuid.uuid4().hex[:8]}"
    env = {
        **os.environ,
        "TANDEM_RUNS_DIR": str(runs),
        "TANDEM_WEB_PORT": str(free_port()),
        "TANDEM_GRPC_PORT": str(free_port()),
        "TANDEM_RECORDER_USER": f"{os.getuid()}:{os.getgid()}",
        "TANDEM_SECRETS_DIR": str(SECRETS),
    }
    dc = [*compose, "-p", project, "-f", str(ROOT / "docker-compose.yml")]

    def run_dc(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [*dc, *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout
        )

    ids: dict[str, str] = {}

    def container_states() -> dict[str, str]:
        states = {}
        for service in CONTAINERS:
            if service not in ids:
                found = run_dc("ps", "-q", service).stdout.split()
                if not found:
                    states[service] = "missing"
                    continue
                ids[service] = found[0]
            fmt = "{{.State.Status}} {{.State.ExitCode}}"
            out = subprocess.run(
                ["docker", "inspect", "-f", fmt, ids[service]], capture_output=True, text=True
            ).stdout.strip()
            states[service] = out or "missing"
        return states

    def networks_of(service: str) -> dict[str, str]:
        """The container's networks (compose's names, without the project) → its IP there."""
        fmt = "{{json .NetworkSettings.Networks}}"
        out = subprocess.run(
            ["docker", "inspect", "-f", fmt, ids[service]], capture_output=True, text=True
        ).stdout
        prefix = f"{project}_"
        return {
            name.removeprefix(prefix): spec["IPAddress"] for name, spec in json.loads(out).items()
        }

    def reached_from(service: str, addresses: list[str]) -> dict[str, str]:
        argv = ["docker", "exec", ids[service], "python", "-c", PROBE, str(PLACEMENT.port)]
        out = subprocess.run([*argv, *addresses], capture_output=True, text=True, timeout=60)
        assert out.returncode == 0, f"probe in {service} failed: {out.stderr}"
        return json.loads(out.stdout)

    def logs() -> str:
        text = run_dc("logs", "--no-color", "--tail", "40").stdout
        (tmp_path / "compose.log").write_text(run_dc("logs", "--no-color").stdout)
        return text

    latest: dict[str, m.Truth] = {}
    plans: list[float] = []
    best = [math.inf, math.inf]
    reached = threading.Event()

    def on_truth(_key: str, truth: m.Truth) -> None:
        latest["truth"] = truth
        x, y, yaw = truth.table
        d_xy = math.hypot(x - goal.x, y - goal.y)
        d_yaw = abs(wrap_angle(yaw - goal.yaw))
        if d_xy < best[0]:
            best[0], best[1] = d_xy, d_yaw
        if d_xy <= tol_xy and d_yaw <= tol_yaw:
            reached.set()

    try:
        up = run_dc("up", "-d", "--no-build", timeout=600)
        assert up.returncode == 0, f"compose up failed:\n{up.stdout}{up.stderr}"

        deadline = time.monotonic() + 300
        while True:
            states = container_states()
            if all(s.startswith("running") for s in states.values()):
                break
            dead = {k: v for k, v in states.items() if v.startswith(("exited", "dead"))}
            assert not dead, f"containers stopped: {dead}\n{logs()}"
            assert time.monotonic() < deadline, f"containers not all running: {states}\n{logs()}"
            time.sleep(2)
        _log("all containers running")

        # The layout is real: each container on its placement's networks only (routers alone
        # on several), and a service reaches a router only if they share a network: another
        # host's router's name does not resolve there, and its addresses are not routed.
        on = {service: networks_of(service) for service in CONTAINERS}
        assert {s: set(nets) for s, nets in on.items()} == NETWORKS
        assert {s for s, nets in on.items() if len(nets) > 1} <= set(ROUTERS)
        services = [s for s in CONTAINERS if s not in ROUTERS]
        shared = {s: {r for r in ROUTERS if NETWORKS[r] & NETWORKS[s]} for s in services}
        apart = {s: [r for r in ROUTERS if r not in shared[s]] for s in services}
        targets = {
            s: [*ROUTERS, *(ip for r in apart[s] for ip in on[r].values())] for s in services
        }
        with ThreadPoolExecutor(len(services)) as pool:
            probed = dict(
                zip(services, pool.map(reached_from, services, targets.values()), strict=True)
            )
        for service, why in probed.items():
            assert {a for a, w in why.items() if w == "reached"} == shared[service], (
                f"{service} on {sorted(NETWORKS[service])}: {why}"
            )
            assert all(why[r] == "unresolved" for r in apart[service]), f"{service}: {why}"
        _log(f"layout checked: {', '.join(f'{s} on {sorted(n)}' for s, n in on.items())}")

        deadline = time.monotonic() + 300
        alive: set[str] = set()
        while alive != set(SERVICES):
            assert time.monotonic() < deadline, (
                f"services not alive after 300 s: missing {sorted(set(SERVICES) - alive)}\n{logs()}"
            )
            time.sleep(2)
            alive = _alive_now()
        _log(f"all services alive ({time.monotonic() - t0:.0f} s since start)")

        config = BusConfig(connect=(ENDPOINT,), secrets=SECRETS, host=OPERATOR_HOST, user=OPERATOR)
        with Bus(config, sender="test_docker") as bus:
            bus.subscribe(bus.keys.truth, m.Truth, on_truth, lambda *a: None)
            bus.subscribe_raw(bus.keys.planner_footsteps, lambda _s: plans.append(time.monotonic()))
            time.sleep(1.0)
            value = json.dumps({"x": goal.x, "y": goal.y, "yaw": goal.yaw})
            sent = _zenoh("put", "-k", "tandem/cmd/goal", "-v", value)
            assert sent.returncode == 0, f"zenoh put failed: {sent.stderr}"
            _log(f"goal sent with the zenoh CLI: {value}")
            t_goal = time.monotonic()
            resent = False
            last_report = 0.0
            while not reached.wait(5.0):
                now = time.monotonic()
                if not plans and not resent and now - t_goal > 60:
                    _zenoh("put", "-k", "tandem/cmd/goal", "-v", value)  # the first one lost?
                    resent = True
                    _log("no plan after 60 s: goal sent again")
                states = container_states()
                dead = {k: v for k, v in states.items() if not v.startswith("running")}
                assert not dead, f"containers stopped during the run: {dead}\n{logs()}"
                if now - last_report > 60:
                    last_report = now
                    truth = latest.get("truth")
                    stamp = f"sim {truth.header.stamp:.1f} s" if truth else "no truth yet"
                    _log(f"{stamp}, closest {best[0]:.3f} m / {math.degrees(best[1]):.1f}°")
                if now - t_goal > GOAL_TIMEOUT:
                    truth = latest.get("truth")
                    where = (
                        "no truth received"
                        if truth is None
                        else (
                            f"table at {tuple(round(v, 3) for v in truth.table)} after "
                            f"{truth.header.stamp:.1f} s of sim time"
                        )
                    )
                    pytest.fail(
                        f"goal ({goal.x}, {goal.y}, {goal.yaw}) not reached within "
                        f"{GOAL_TIMEOUT:.0f} s wall: closest {best[0]:.3f} m (tolerance {tol_xy}) "
                        f"/ {math.degrees(best[1]):.1f}° (tolerance "
                        f"{math.degrees(tol_yaw):.1f}°); {where}; plans seen {len(plans)}"
                    )
            truth = latest["truth"]
            _log(
                f"goal reached at sim {truth.header.stamp:.1f} s after "
                f"{time.monotonic() - t_goal:.0f} s wall"
            )

        # SIGTERM to every container (reverse dependency order); all stop cleanly.
        stop = run_dc("stop", "-t", "60", timeout=600)
        assert stop.returncode == 0, stop.stderr
        states = container_states()
        log_text = logs()
        unclean = {k: v for k, v in states.items() if v != "exited 0"}
        assert not unclean, f"not a clean stop: {unclean}\n{log_text}"
        full = (tmp_path / "compose.log").read_text()
        assert "run written" in full, "the recorder did not finish its file"
    finally:
        run_dc("down", "-v", "--remove-orphans", "-t", "60", timeout=600)

    files = sorted(runs.glob("*.mcap"))
    assert files, f"no MCAP in {runs}: {list(runs.iterdir())}"
    messages, contents = read_run(files[-1])
    assert not contents.truncated, f"{files[-1]} has no footer"
    keys = {msg.key for msg in messages}
    assert "tandem/sim/truth" in keys and "tandem/cmd/goal" in keys, sorted(keys)[:20]
    assert "scenario.toml" in contents.attachments
    _log(f"{files[-1].name}: {len(messages)} messages, {len(keys)} keys")
