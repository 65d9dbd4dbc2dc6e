"""Fig. 2 on "real hosts" as README "Across hosts" gives it: one ``tandem up --placement
FILE --on HOST --secrets DIR/per-host/HOST`` per host, each on its own machine with its own
share of the secrets from ``tandem certs DIR --placement FILE``. The machines are network
namespaces on one LAN (a bridge), each host one address, as real hosts on a switch; no
launcher knows of namespaces. Root only."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from common import config as cfg
from common import messages as m
from common.placement import FIG2
from common.security.command import main as certs
from common.security.placed import PER_HOST
from services.launcher import netns
from services.recorder.analysis import analyse
from tests.conftest import ROOT
from tests.deployment import assert_transport_ok, read_messages
from tests.test_behaviour_fixtures import assert_recorded_truth_matches_the_fixture

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(netns.usable() is not None, reason=f"ip netns: {netns.usable()}"),
]
HOSTS = ("central", "robot1", "robot2", "world")
LAN = "lan"


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True)


def _lan(tmp_path: Path) -> tuple[dict[str, str], Path]:
    """A namespace per host on one bridge, 10.77.250.10+i; the placement with addresses."""
    ns = {h: f"tdm{os.getpid()}-{h}" for h in (*HOSTS, LAN)}
    _ip("netns", "add", ns[LAN])
    _ip("-n", ns[LAN], "link", "add", "name", "br0", "type", "bridge")
    _ip("-n", ns[LAN], "link", "set", "br0", "up")
    text = FIG2.read_text()
    for i, host in enumerate(HOSTS, start=10):
        _ip("netns", "add", ns[host])
        _ip("-n", ns[host], "link", "set", "lo", "up")
        _ip("link", "add", "name", "eth0", "netns", ns[host], "type", "veth", "peer", "name",
            f"h-{host}", "netns", ns[LAN])  # fmt: skip
        _ip("-n", ns[LAN], "link", "set", f"h-{host}", "master", "br0", "up")
        _ip("-n", ns[host], "addr", "add", f"10.77.250.{i}/24", "dev", "eth0")
        _ip("-n", ns[host], "link", "set", "eth0", "up")
        text = text.replace(f"[hosts.{host}]\n", f'[hosts.{host}]\naddress = "10.77.250.{i}"\n')
    placement = tmp_path / "hosts.toml"
    placement.write_text(text)
    return ns, placement


@pytest.mark.timeout(420)
def test_one_launcher_per_real_host_runs_fig2_to_the_goal_with_the_single_host_truth(
    tmp_path: Path,
) -> None:
    ns, placement = _lan(tmp_path)
    procs: dict[str, subprocess.Popen] = {}
    try:
        assert certs([str(tmp_path / "secrets"), "--placement", str(placement)]) == 0
        for host in ("world", "robot1", "robot2", "central"):  # the central one sends the goal
            args = ["--placement", str(placement), "--on", host, "--quiet"]
            # Each host gets its own share of the secrets only, as README says to copy them.
            share = tmp_path / "secrets" / PER_HOST / host
            args += ["--secrets", str(share), "--out", str(tmp_path / host)]
            args += ["--exit-on-goal", "--timeout", "300"] if host == "central" else []
            procs[host] = subprocess.Popen(
                [
                    "ip",
                    "netns",
                    "exec",
                    ns[host],
                    sys.executable,
                    "-m",
                    "services.launcher.up",
                    *args,
                ],
                cwd=ROOT,
                stdout=open(tmp_path / f"{host}.log", "wb"),  # noqa: SIM115
                stderr=subprocess.STDOUT,
                env={**os.environ, "NO_COLOR": "1"},
            )
            time.sleep(1.0)
        status = procs["central"].wait(360)
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in procs.values():
            try:
                proc.wait(60)
            except subprocess.TimeoutExpired:
                proc.kill()
        for name in ns.values():
            subprocess.run(["ip", "netns", "del", name], capture_output=True)
    log = (tmp_path / "central.log").read_text()
    assert status == 0, log[-4000:]
    for host in HOSTS:
        text = (tmp_path / f"{host}.log").read_text()
        assert "msg=refused" not in text, (host, text[-3000:])
        assert f"router.{host} is up" in text, (host, text[-3000:])
    mcap = Path(re.findall(r"MCAP: (\S+)", log)[-1])
    assert_transport_ok(analyse(mcap), cfg.load_scenario())
    # The world's simulator outlives the central MPC (its launcher stops on its own Ctrl-C,
    # after central's): the ticks from the MPC's last command on are not the fixture's.
    last = read_messages(mcap, "tandem/robot/1/com_cmd", m.ComCmd)[-1].header.tick
    truths = read_messages(mcap, "tandem/sim/truth", m.Truth)
    assert_recorded_truth_matches_the_fixture(truths, upto=last)
