"""A partition across hosts: robot 2's computer drops off the network mid-walk (both its
links down: the Wi-Fi to the central PC and its internal bus to the world), in the Fig. 2
placement in namespaces. The MPC and robot 1 stop safely, the simulator goes on. Root only.

Both links go down because a cut of the Wi-Fi alone is not a partition here: the world's
router links both robots' buses, so zenoh's router mesh would carry robot 2's traffic over
world → robot 1 → central (docs/architecture.md, "Placement").
"""

from __future__ import annotations

import re
import subprocess
import time

import pytest

from common import messages as m
from common.placement import FIG2, load_placement
from services.launcher import netns
from services.recorder.analysis import RunReport, analyse
from tests.conftest import ZENOH_CLI
from tests.deployment import Launched, read_messages

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(netns.usable() is not None, reason=f"ip netns: {netns.usable()}"),
]
CUT_AT_S = 15.0
"""Sim time of the cut, s: the pair is walking."""
AFTER_S = 3.0
"""Sim time the run goes on after the MPC's stop, s."""


def _sim_time(log: str) -> float:
    found = re.findall(r"\] sim +([\d.]+) s", log)
    return float(found[-1]) if found else -1.0


def _wait(run: Launched, until: float, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while _sim_time(run.log()) < until:
        assert run.proc.poll() is None, run.log()[-3000:]
        assert time.monotonic() < deadline, f"sim time {_sim_time(run.log())} < {until}"
        time.sleep(0.2)


def _operator_asks(run: Launched, key: str) -> str:
    """The real zenoh CLI, as the operator on the launcher's machine (the root namespace),
    with the config the launcher printed: a get on ``key`` under the run's root."""
    config = re.search(r"CLI: zenoh --config (\S+)", run.log())
    assert config, run.log()[-3000:]
    done = subprocess.run(
        [ZENOH_CLI, "--config", config.group(1), "get", "-s", run.key(key), "--decoder", "json"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


@pytest.fixture(scope="module")
def partitioned(tmp_path_factory: pytest.TempPathFactory) -> tuple[Launched, RunReport]:
    tmp = tmp_path_factory.mktemp("partition")
    run = Launched(tmp, ["--placement", str(FIG2), "--progress-every", "0.5"])
    try:
        _wait(run, CUT_AT_S, timeout=120)
        status = _operator_asks(run, "simulator/status")
        net = netns.Network(run.proc.pid, 0, tuple(load_placement(FIG2).hosts))
        net.cut("robot2", "central")
        net.cut("world", "robot2")
        cut_wall = time.monotonic()
        # The agents' and the simulator's waits hold the ticks until robot 2's token is
        # lost (zenoh's lease, 10 s wall); then the run goes on without it.
        _wait(run, _sim_time(run.log()) + 1.0, timeout=60)
        _wait(run, _sim_time(run.log()) + AFTER_S, timeout=60)
        assert time.monotonic() - cut_wall < 90
    finally:
        run.close()  # Ctrl-C: the launcher stops everything, the recorder its file
    assert run.proc.returncode == 0, run.log()[-4000:]
    assert '"state"' in status, status  # the operator's CLI, from the root namespace
    assert not [n for n in netns.namespaces() if n.startswith(f"tdm{run.proc.pid}-")]
    return run, analyse(run.mcap(), keep=True)


def test_robot_1_and_the_mpc_stop_within_half_a_second_after_robot_2_drops_off(
    partitioned,
) -> None:
    run, report = partitioned
    gone_at = report.states[2][-1].header.stamp  # robot 2's last state the central PC saw
    assert gone_at >= CUT_AT_S - 0.5
    partner = [s for s in report.states[1] if s.header.stamp > gone_at]
    halted = next(s for s in partner if not s.walking)
    assert halted.header.stamp - gone_at <= 0.5, "robot 1 walked on"
    assert "partner" in halted.reason, halted.reason
    assert not any(s.walking for s in partner if s.header.stamp >= halted.header.stamp)
    commands = read_messages(run.mcap(), f"{run.root}/robot/1/com_cmd", m.ComCmd)
    stops = [c for c in commands if c.header.stamp > gone_at and c.safe_stop]
    assert stops and stops[0].header.stamp - gone_at <= 0.5, "the MPC did not safe-stop"
    assert not any(not c.safe_stop for c in commands if c.header.stamp >= stops[0].header.stamp), (
        "the MPC walked robot 1 on"
    )
    assert "robot_agent.2 liveliness lost" in run.log()
    assert report.truth[-1].header.stamp - gone_at >= AFTER_S, "the simulator stopped"


@pytest.mark.xfail(
    strict=True,
    reason="known, not yet explained: the simulator's lockstep-timeout hold stops both bases"
    " at once for the ticks until robot 2's token is lost (zenoh's 10 s lease); one tick"
    " after the MPC's first safe-stop command that follows, both robots' measured ZMP is"
    " outside the support polygon for that one tick",
)
def test_the_zmp_stays_in_support_through_the_partition(partitioned) -> None:
    _, report = partitioned
    gone_at = report.states[2][-1].header.stamp
    outside = [
        (t.header.tick, i + 1)
        for t in report.truth
        if t.header.stamp > gone_at
        for i, r in enumerate(t.robots)
        if not r.zmp_in_support
    ]
    assert not outside, f"ZMP outside the support polygon (tick, robot): {outside}"
