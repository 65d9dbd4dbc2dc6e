"""A partition across hosts: robot 2's computer drops off the network mid-walk (both its
links down: the Wi-Fi to the central PC and its internal bus to the world), in the Fig. 2
placement in namespaces. The MPC and robot 1 stop safely, the simulator goes on; the links
back, the pair walks on to the goal from where it was held. Root only.

Both links go down because a cut of the Wi-Fi alone is not a partition here: the world's
router links both robots' buses, so zenoh's router mesh would carry robot 2's traffic over
world → robot 1 → central (docs/architecture.md, "Placement").
"""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from common import messages as m
from common.config import load_scenario
from common.placement import FIG2, load_placement
from services.launcher import netns
from services.recorder.analysis import RunReport, analyse
from tests.conftest import ZENOH_CLI, wait_for
from tests.deployment import Launched, read_messages

pytestmark = [
    pytest.mark.slow,
    pytest.mark.timeout(1500),  # the fixture's run: to the cut, the partition, then the goal
    pytest.mark.skipif(netns.usable() is not None, reason=f"ip netns: {netns.usable()}"),
]
CUT_AT_S = 15.0
"""Sim time of the cut, s: the pair is walking."""
_START = load_scenario().world.start
GOAL = ["--goal", f"{_START.x + 0.6},{_START.y},{_START.yaw}"]
"""A goal 0.6 m ahead of the default start (a walk of about 35 s): past the cut, and on."""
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


def _launch(tmp: Path) -> Launched:
    """Fig. 2 in namespaces, walking to :data:`GOAL`; exits 0 once the table is there."""
    args = ["--placement", str(FIG2), "--progress-every", "0.5", "--exit-on-goal", *GOAL]
    return Launched(tmp, [*args, "--timeout", "900"])


@dataclass
class Partition:
    """The run, its report, and the sim times of the partition (s)."""

    run: Launched
    report: RunReport
    gone_at: float
    """Robot 2's last state the central PC saw before the cut."""
    mended_at: float
    """Sim time the links came back (the simulator's, as the launcher's log gave it)."""

    def during(self, stamp: float) -> bool:
        return self.gone_at < stamp < self.mended_at


@pytest.fixture(scope="module")
def partitioned(tmp_path_factory: pytest.TempPathFactory) -> Partition:
    tmp = tmp_path_factory.mktemp("partition")
    run = _launch(tmp)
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
        mended_at = _sim_time(run.log())
        net.mend("robot2", "central")
        net.mend("world", "robot2")
        code = run.wait(900)  # --exit-on-goal: 0 once the table is at the goal
    finally:
        run.close()  # Ctrl-C: the launcher stops everything, the recorder its file
    assert code == 0, run.log()[-4000:]
    assert '"state"' in status, status  # the operator's CLI, from the root namespace
    assert not [n for n in netns.namespaces() if n.startswith(f"tdm{run.proc.pid}-")]
    report = analyse(run.mcap(), keep=True)
    gone_at = max(s.header.stamp for s in report.states[2] if s.header.stamp < mended_at)
    return Partition(run, report, gone_at, mended_at)


def test_robot_1_and_the_mpc_stop_within_half_a_second_after_robot_2_drops_off(
    partitioned: Partition,
) -> None:
    p = partitioned
    assert p.gone_at >= CUT_AT_S - 0.5
    partner = [s for s in p.report.states[1] if p.during(s.header.stamp)]
    halted = next(s for s in partner if not s.walking)
    assert halted.header.stamp - p.gone_at <= 0.5, "robot 1 walked on"
    assert "partner" in halted.reason, halted.reason
    assert not any(s.walking for s in partner if s.header.stamp >= halted.header.stamp)
    commands = read_messages(p.run.mcap(), f"{p.run.root}/robot/1/com_cmd", m.ComCmd)
    commands = [c for c in commands if p.during(c.header.stamp)]
    stops = [c for c in commands if c.safe_stop]
    assert stops and stops[0].header.stamp - p.gone_at <= 0.5, "the MPC did not safe-stop"
    assert not any(not c.safe_stop for c in commands if c.header.stamp >= stops[0].header.stamp), (
        "the MPC walked robot 1 on"
    )
    assert "robot_agent.2 liveliness lost" in p.run.log()
    assert p.mended_at - p.gone_at >= AFTER_S, "the simulator stopped"


def test_the_links_back_the_pair_walks_on_to_the_goal_from_where_it_was_held(
    partitioned: Partition,
) -> None:
    """Robot 2's agent finds its robot stopped stepping without it and forgets the plan
    (services/robot_agent/agent.py); the planner plans the last goal again from where the
    pair stands, both walk it from the same tick, and the table reaches the goal."""
    p = partitioned
    planner = load_scenario().planner
    assert p.report.reached(planner.goal_tolerance_xy, planner.goal_tolerance_yaw), p.report.lines()
    assert p.report.collision_ticks == 0, p.report.lines()
    again = [s for s in p.report.states[2] if s.header.stamp >= p.mended_at]
    assert any("plan forgotten" in s.reason for s in again), {s.reason for s in again}
    plans = read_messages(p.run.mcap(), f"{p.run.root}/planner/footsteps", m.PlannerFootsteps)
    assert [x for x in plans if x.header.stamp >= p.mended_at], "no plan after the links came back"
    walked = [s.header.tick for s in again if s.walking]
    assert walked, "robot 2 never walked again"
    by_tick = {s.header.tick: s.walking for s in p.report.states[1]}
    alone = [k for k in walked if not by_tick.get(k, False)]
    assert not alone, f"robot 2 walked without robot 1 on ticks {alone[:20]}"
    outside = [
        (t.header.tick, i + 1)
        for t in p.report.truth
        if t.header.stamp >= p.mended_at
        for i, r in enumerate(t.robots)
        if not r.zmp_in_support
    ]
    assert not outside, f"ZMP outside the support polygon after the mend (tick, robot): {outside}"


def test_the_zmp_stays_in_the_support_polygon_through_the_partition(
    partitioned: Partition,
) -> None:
    """Until robot 2's token is lost, a tick without its agent's arm command steps on the
    MPC's CoM commands (its gradual stop), robot 2 finishing the step it is in; a tick whose
    CoM commands the routers' re-routing lost is held by the bases' watchdog, braking on
    their own servos. Neither stops a base at once, which takes the measured ZMP out."""
    p = partitioned
    outside = [
        (t.header.tick, i + 1)
        for t in p.report.truth
        if p.during(t.header.stamp)
        for i, r in enumerate(t.robots)
        if not r.zmp_in_support
    ]
    assert not outside, f"ZMP outside the support polygon (tick, robot): {outside}"


@pytest.fixture(scope="module")
def router_restarted(tmp_path_factory: pytest.TempPathFactory) -> Partition:
    """Robot 2's router killed mid-walk; the launcher restarts it (a router always
    restarts), and robot 2's agent, whose session only knew that router, comes back."""
    tmp = tmp_path_factory.mktemp("router")
    run = _launch(tmp)
    try:
        _wait(run, CUT_AT_S, timeout=120)
        os.kill(run.pid_of("router.robot2"), signal.SIGKILL)
        killed_at = _sim_time(run.log())
        wait_for(
            lambda: "router.robot2 restarted" in run.log() or run.proc.poll() is not None,
            timeout=120,
            interval=0.2,
            what="the launcher restarting router.robot2",
        )
        assert run.proc.poll() is None, run.log()[-3000:]
        back_at = _sim_time(run.log())
        code = run.wait(900)
    finally:
        run.close()
    assert code == 0, run.log()[-4000:]
    report = analyse(run.mcap(), keep=True)
    gone_at = max(s.header.stamp for s in report.states[2] if s.header.stamp <= killed_at)
    return Partition(run, report, gone_at, back_at)


def test_robot_2s_router_restarted_mid_walk_the_pair_holds_and_walks_on_to_the_goal(
    router_restarted: Partition,
) -> None:
    """As after the partition: robot 2's robot stopped stepping while its agent's router
    was gone (its token went with it), so the agent forgets its plan; neither robot walks
    without the other; the planner plans the last goal again and the pair reaches it, the
    ZMP in support throughout."""
    p = router_restarted
    reasons = {s.reason for s in p.report.states[2] if s.header.stamp > p.gone_at}
    assert any("plan forgotten" in r for r in reasons), reasons
    walking = {r: {s.header.tick: s.walking for s in p.report.states[r]} for r in (1, 2)}
    alone = {
        r: [k for k, w in walking[r].items() if w and not walking[3 - r].get(k, False)]
        for r in (1, 2)
    }
    assert not alone[2], f"robot 2 walked alone on ticks {alone[2][:20]}"
    # Robot 1 lands the step it is in (a hold takes at most one swing) when robot 2 stops.
    scenario = load_scenario()
    gait = scenario.gait
    swing = math.ceil((1 - gait.double_support_ratio) * gait.step_duration / scenario.model.T)
    assert len(alone[1]) <= swing + 1, f"robot 1 walked alone on ticks {alone[1][:40]}"
    planner = scenario.planner
    assert p.report.reached(planner.goal_tolerance_xy, planner.goal_tolerance_yaw), p.report.lines()
    assert p.report.collision_ticks == 0, p.report.lines()
    assert p.report.zmp_in_support_ratio == 1.0, p.report.lines()
