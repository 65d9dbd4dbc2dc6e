"""The paper's Fig. 2 placement on this machine: each host a network namespace with its own
router, the processes inside their hosts' namespaces, mutual TLS across hosts, lockstep
(``tandem up --placement``). Real namespaces, routers and processes; root only."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from common import config as cfg
from common import messages as m
from common.placement import FIG2
from services.launcher import netns
from services.recorder.analysis import analyse
from tests.conftest import ROOT
from tests.deployment import Launched, assert_transport_ok, read_messages
from tests.test_behaviour_fixtures import assert_recorded_truth_matches_the_fixture

pytestmark = pytest.mark.skipif(
    netns.usable() is not None, reason=f"ip netns not usable here: {netns.usable()}"
)


def _ours(pid: int) -> list[str]:
    """The network namespaces (and the operator's veth) of the launcher ``pid``."""
    links = subprocess.run(["ip", "-o", "link"], capture_output=True, text=True).stdout
    return [n for n in netns.namespaces() if n.startswith(f"tdm{pid}-")] + re.findall(
        rf"tdm{pid}o", links
    )


@pytest.mark.slow
@pytest.mark.timeout(420)
def test_fig2_in_namespaces_reaches_the_goal_with_the_single_host_truth(tmp_path: Path) -> None:
    """The default scenario, placed as in Fig. 2: goal reached safely, nothing refused, and
    every recorded tick's truth is the single-host run's (the fixture, to 1e-6): lockstep
    is deterministic across hosts. Afterwards no namespace of the run is left."""
    run = Launched(tmp_path, ["--placement", str(FIG2), "--exit-on-goal", "--timeout", "300"])
    status = run.wait(360)
    log = run.log()
    assert status == 0, log[-4000:]
    assert re.search(r"placement: tdm\d+-central 10\.77\.", log), log[:2000]
    assert "secure: mutual TLS, passwords, access control" in log
    assert "msg=refused" not in log, log[-4000:]
    assert not _ours(run.proc.pid), _ours(run.proc.pid)
    mcap = run.mcap()
    # Every process ran inside its host's namespace: each router says where it listens.
    run_log = next(mcap.parent.glob("run-*.log")).read_text()
    for host in ("central", "robot1", "robot2", "world"):
        assert re.search(rf"router up\" listen=tls/10\.77\..* host=router\.{host}", run_log), host
    report = analyse(mcap)
    assert_transport_ok(report, cfg.load_scenario())
    assert_recorded_truth_matches_the_fixture(read_messages(mcap, run.key("sim/truth"), m.Truth))


@pytest.mark.slow
@pytest.mark.timeout(420)
def test_in_real_time_over_wifi_links_the_pair_reaches_its_goal(tmp_path: Path) -> None:
    """``placements/fig2_wifi.toml`` (each robot's Wi-Fi at 5 ± 3 ms one way and 1 % loss),
    ``--realtime``: ticks whose commands come late use the latest ones (deadline misses, the
    simulator's status counts them), and the pair still carries the table to a goal 0.4 m
    ahead, safely. The latency figures, over 5 minutes and against loopback, are the
    benchmark's (``tandem bench realtime --placement``, docs/benchmarks.md)."""
    start = cfg.load_scenario().world.start
    goal = f"{start.x + 0.4},{start.y},{start.yaw}"
    wifi = FIG2.parent / "fig2_wifi.toml"
    args = ["--placement", str(wifi), "--realtime", "--goal", goal, "--exit-on-goal"]
    run = Launched(tmp_path, [*args, "--timeout", "300"])
    status = run.wait(360)
    log = run.log()
    assert status == 0, log[-4000:]
    assert "msg=refused" not in log, log[-4000:]
    report = analyse(run.mcap())
    assert report.collision_ticks == 0 and report.zmp_in_support_ratio >= 0.99, report.lines()
    assert report.realtime and "ticks missed their deadline" in log, log[-3000:]


def test_a_failed_start_leaves_no_namespace_behind(tmp_path: Path) -> None:
    """A run that cannot start (its scenario is missing) deletes the namespaces it made."""
    missing = ["--scenario", str(tmp_path / "missing.toml"), "--out", str(tmp_path), "--quiet"]
    done = subprocess.run(
        [sys.executable, "-m", "services.launcher.up", "--placement", str(FIG2), *missing],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode != 0
    assert "network namespaces deleted: tdm" in done.stdout, done.stdout + done.stderr
    pid = int(re.search(r"tdm(\d+)-central", done.stdout).group(1))
    assert not _ours(pid)


def test_a_crashed_runs_namespaces_are_removed_with_a_message(tmp_path: Path) -> None:
    """Namespaces named for a launcher that is gone are deleted, and it says so."""
    dead = subprocess.Popen([sys.executable, "-c", ""])
    dead.wait()
    name = f"tdm{dead.pid}-robot1"
    subprocess.run(["ip", "netns", "add", name], check=True)
    said: list[str] = []
    try:
        assert name in netns.clean_stale(said.append)
    finally:
        subprocess.run(["ip", "netns", "del", name], capture_output=True)
    assert name not in netns.namespaces()
    assert said and "crashed run" in said[0] and name in said[0]


def test_a_live_runs_namespaces_are_kept() -> None:
    """Only a dead launcher's namespaces are stale: this process's are not touched."""
    name = f"tdm{os.getpid()}-robot1"
    subprocess.run(["ip", "netns", "add", name], check=True)
    try:
        assert name not in netns.clean_stale(lambda _: None)
        assert name in netns.namespaces()
    finally:
        subprocess.run(["ip", "netns", "del", name], capture_output=True)


_RECEIVE = """
import socket, sys, time
udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); udp.bind(("0.0.0.0", 9001))
tcp = socket.socket(); tcp.bind(("0.0.0.0", 9002)); tcp.listen()
print("ready", flush=True)
udp.settimeout(2.0); got = 0
try:
    while True:
        udp.recv(100); got += 1
except TimeoutError:
    pass
c, _ = tcp.accept(); n = 0; start = time.monotonic()
while (chunk := c.recv(65536)):
    n += len(chunk)
print(got, n, time.monotonic() - start, flush=True)
"""

_DATAGRAMS = """
import socket, sys, time
udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
for _ in range(400):
    try:
        udp.sendto(b"x" * 20, (sys.argv[1], 9001))
    except PermissionError:  # dropped on the way out: iptables says so to the sender
        pass
    time.sleep(0.001)
"""
_STREAM = """
import socket, sys
tcp = socket.create_connection((sys.argv[1], 9002)); tcp.sendall(b"y" * 100_000); tcp.close()
"""


def test_a_links_rate_limit_and_loss_shape_its_traffic() -> None:
    """``[[link]]``: robot2–central losing half its packets, about half of 400 datagrams
    arrive; robot1–central at 800 kbit/s, 100 kB take over 0.8 s (32 kbit of burst aside)."""
    from common.placement import load_placement, placement_from_dict

    raw = msgspec_builtins(load_placement())
    raw["link"] = [
        {"between": ["central", "robot2"], "loss": 0.5},
        {"between": ["robot1", "central"], "rate_kbit": 800},
    ]
    placement = placement_from_dict(raw)
    net = netns.create(placement)
    try:
        receiver = subprocess.Popen(
            [*net.exec("central"), sys.executable, "-c", _RECEIVE],
            stdout=subprocess.PIPE,
            text=True,
        )
        assert receiver.stdout is not None and receiver.stdout.readline().strip() == "ready"
        lossy, slow = net.address("central", "robot2"), net.address("central", "robot1")
        subprocess.run([*net.exec("robot2"), sys.executable, "-c", _DATAGRAMS, lossy], check=True)
        time.sleep(2.5)  # the receiver's wait for more datagrams ends
        subprocess.run([*net.exec("robot1"), sys.executable, "-c", _STREAM, slow], check=True)
        got, n, seconds = receiver.stdout.readline().split()
        receiver.wait(10)
    finally:
        net.delete()
    assert 120 <= int(got) <= 280, got
    assert int(n) == 100_000 and float(seconds) > 0.8, (n, seconds)


def msgspec_builtins(placement: object) -> dict:
    import msgspec

    return msgspec.to_builtins(placement)


_STAND_IN = """
import socket, sys
server = socket.create_server((sys.argv[1], int(sys.argv[2]))); print("ready", flush=True)
conn, _ = server.accept()
while (data := conn.recv(100)):
    conn.sendall(data)
"""
_PING = """
import socket, sys, time
for _ in range(100):
    try:
        tcp = socket.create_connection((sys.argv[1], int(sys.argv[2])), timeout=1.0); break
    except OSError:
        time.sleep(0.05)
tcp.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
rtts = []
for i in range(20):
    start = time.monotonic(); tcp.sendall(b"ping"); assert tcp.recv(4) == b"ping"
    rtts.append(time.monotonic() - start)
print(min(rtts), sum(rtts) / len(rtts), flush=True)
"""


def test_a_delayed_link_puts_a_relay_between_its_routers() -> None:
    """``[[link]] delay_ms = 5, jitter_ms = 3`` on robot1–central: robot1's router dials a
    relay on central's address of that link (the relay's port), the relay runs in central's
    namespace and forwards to central's router's port there; the undelayed links dial the
    routers directly. Run for real in the namespaces (a stand-in for central's router),
    robot1's round trips through the relay take at least 4 ms (two legs of 2-8 ms)."""
    from common.placement import load_placement, placement_from_dict
    from services.launcher import placed

    raw = msgspec_builtins(load_placement())
    raw["link"] = [{"between": ["robot1", "central"], "delay_ms": 5.0, "jitter_ms": 3.0}]
    placement = placement_from_dict(raw)
    net = netns.create(placement)
    procs: list[subprocess.Popen] = []
    try:
        children = {c.name: c for c in placed.place([], placement, net)}
        central = net.address("central", "robot1")
        relay_at = f"{central}:{placed.relay_port(placement.port)}"
        relay = children["relay.robot1-central"]
        assert [n for n in children if n.startswith("relay.")] == ["relay.robot1-central"]
        assert relay.argv[:4] == net.exec("central")
        assert relay.argv[relay.argv.index("--listen") + 1] == relay_at
        assert relay.argv[relay.argv.index("--upstream") + 1] == f"{central}:{placement.port}"
        assert f"tls/{relay_at}" in children["router.robot1"].argv
        robot2_dials = f"tls/{net.address('central', 'robot2')}:{placement.port}"
        assert robot2_dials in children["router.robot2"].argv
        stand_in = subprocess.Popen(
            [*net.exec("central"), sys.executable, "-c", _STAND_IN, central, str(placement.port)],
            stdout=subprocess.PIPE,
            text=True,
        )
        procs.append(stand_in)
        assert stand_in.stdout is not None and stand_in.stdout.readline().strip() == "ready"
        procs.append(subprocess.Popen(relay.argv, cwd=ROOT, stderr=subprocess.DEVNULL))
        ping = [*net.exec("robot1"), sys.executable, "-c", _PING, *relay_at.split(":")]
        done = subprocess.run(ping, capture_output=True, text=True, timeout=30, check=True)
        fastest, mean = (float(v) for v in done.stdout.split())
    finally:
        for proc in procs:
            proc.kill()
            proc.wait()
        net.delete()
    # Never early: both legs hold at least 2 ms each; a busy CPU only adds (the benchmark's).
    assert fastest > 0.004 and mean > 0.006, (fastest, mean)
