"""A service process killed mid-walk and started again, while the others keep running.

The launcher stops everything when the MPC, an agent or the simulator dies without
``--restart`` (the kill tests in test_end_to_end.py; test_supervision.py restarts under the
launcher); here the services run one by one, as under docker compose or by hand, so that one can be
restarted. Each run is judged from the recorder's MCAP, up to 10 s of walking after the
restart (the e2e tests walk to the goal). Slow: about a minute each.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Callable
from pathlib import Path

import pytest

from common import config as cfg
from common import messages as m
from services.recorder.analysis import RunReport, analyse
from tests.conftest import Proc, start_router, wait_for
from tests.deployment import assert_carried_safely, read_messages

pytestmark = pytest.mark.slow

SERVICES = {
    "recorder": ["-m", "services.recorder", "--rerun", "none"],
    "planner": ["-m", "services.planner"],
    "central_mpc": ["-m", "services.central_mpc"],
    "robot_agent.1": ["-m", "services.robot_agent", "--robot", "1"],
    "robot_agent.2": ["-m", "services.robot_agent", "--robot", "2"],
    "simulator": ["-m", "services.simulator", "--wait-for-plan"],
}


class Services:
    """Every service as its own process on a test router, the default scenario's goal sent."""

    def __init__(self, tmp: Path) -> None:
        self.scenario = cfg.load_scenario()
        self.env, self.router = start_router(tmp)
        self.procs = {name: self.start(name) for name in SERVICES}
        self.bus = self.env.bus()
        self._truth = self.bus.latest(self.bus.keys.truth, m.Truth)
        self._states = {i: self.bus.latest(self.bus.keys.state(i), m.RobotState) for i in (1, 2)}
        self.send_goal()

    def start(self, name: str) -> Proc:
        extra = ["--out", str(self.env.tmp / "runs")] if name == "recorder" else []
        proc = self.env.spawn(name, *SERVICES[name], *extra)
        with self.env.bus() as bus:
            wait_for(
                lambda: bus.alive(bus.keys.alive(name)) or not proc.alive(),
                timeout=60,
                what=f"{name} up",
            )
        assert proc.alive(), proc.log()[-3000:]
        return proc

    def send_goal(self) -> None:
        goal = self.scenario.world.goal
        assert goal is not None
        self.bus.put(self.bus.keys.goal, m.Goal(x=goal.x, y=goal.y, yaw=goal.yaw))

    def sim_time(self) -> float:
        latest = self._truth.get()
        return -1.0 if latest is None else latest.header.stamp

    def state(self, robot: int) -> m.RobotState | None:
        return self._states[robot].get()

    def wait_sim(self, until: float, what: str) -> None:
        wait_for(lambda: self.sim_time() >= until, timeout=600, interval=0.2, what=what)

    def restart(self, name: str, down_for: float = 1.0) -> tuple[float, float]:
        """``kill -9`` of ``name``, ``down_for`` s of sim time, then a new one: the sim times
        (s) of the kill and of the restart."""
        self.procs[name].kill9()
        killed_at = self.sim_time()
        self.wait_sim(killed_at + down_for, f"{down_for} s without {name}")
        self.procs[name] = self.start(name)
        return killed_at, self.sim_time()

    def stop(self) -> tuple[Path, RunReport]:
        """Stop everything (the recorder last) and read the run back."""
        self.bus.close()
        for name in ("simulator", "robot_agent.1", "robot_agent.2", "central_mpc", "planner"):
            self.procs[name].stop()
        self.procs["recorder"].stop(60)
        self.router.stop()
        found = re.search(r"msg=recording file=(\S+)", self.procs["recorder"].log())
        assert found, self.procs["recorder"].log()[-3000:]
        mcap = Path(found.group(1))
        report = analyse(mcap, keep=True)
        assert report.lost == 0
        return mcap, report


def _run(tmp: Path, scenario: Callable[[Services], None]) -> tuple[Services, Path, RunReport]:
    services = Services(tmp)
    try:
        scenario(services)
    finally:
        mcap, report = services.stop()
    return services, mcap, report


def test_a_restarted_mpc_takes_over_from_the_held_commands_and_the_pair_walks_on_in_sync(
    tmp_path: Path,
) -> None:
    """Killed after 30 s of walking, when each robot's odometry has drifted ≈ 1.3 cm its own
    way: the fresh MPC continues from the references the bases hold, so no command steps."""
    times: dict[str, float] = {}

    def scenario(services: Services) -> None:
        services.wait_sim(30.0, "30 s of walking")
        times["killed"], times["restarted"] = services.restart("central_mpc")
        services.wait_sim(times["restarted"] + 10.0, "10 s of walking after the restart")

    services, mcap, report = _run(tmp_path, scenario)
    commands = read_messages(mcap, f"{services.env.root}/robot/1/com_cmd", m.ComCmd)
    # The MPC's gap: the one pause of more than half a second between two commands.
    pairs = itertools.pairwise(commands)
    gaps = [(a, b) for a, b in pairs if b.header.stamp - a.header.stamp > 0.5]
    assert len(gaps) == 1, [(a.header.stamp, b.header.stamp) for a, b in gaps]
    _, after = gaps[0]
    # The base came to rest on its (settled) reference while the MPC was gone; the first
    # command after the restart must continue from it.
    held = [s for s in report.states[1] if s.header.stamp < after.header.stamp][-1]
    assert held.com_reference is not None
    step = math.dist(held.com_reference, after.com)
    stepped = f"the restarted MPC stepped robot 1's CoM by {step * 100:.2f} cm"
    assert step < 1e-3, "\n".join([stepped, *report.lines()])
    assert_carried_safely(report, services.scenario)
    assert report.fsm_states_seen == {1}, report.lines()  # RP_err within eps1 throughout
    assert any(s.walking for s in report.states[1] if s.header.stamp > times["restarted"])
    # From the news of the MPC's end, a robot lands its swing foot (at most one swing) and
    # walks no more until the restarted MPC's first command (the record's own clock: the
    # test's reading of the sim time when it restarted the process may lag under load).
    g = services.scenario.gait
    swing = (1 - g.double_support_ratio) * g.step_duration
    back = after.header.stamp
    for robot in (1, 2):
        states = [s for s in report.states[robot] if s.header.stamp < back]
        news = next(s.header.stamp for s in states if s.reason == "central MPC gone")
        down = [s for s in states if s.header.stamp > news + swing]
        assert down and not any(s.walking for s in down), f"robot {robot} walked without the MPC"
    log = services.procs["central_mpc"].log()
    assert "took over the held CoM references" in log, log[-3000:]


def test_a_restarted_agent_gets_the_last_goal_planned_again_and_the_pair_walks_on_in_sync(
    tmp_path: Path,
) -> None:
    """A fresh agent knows no plan; its partner walking on alone stepped away from a CoM the
    MPC held still, and holding for a new goal stopped the carry: the planner plans the last
    goal again from where the pair stands, and both walk it."""
    times: dict[str, float] = {}

    def scenario(services: Services) -> None:
        services.wait_sim(10.0, "10 s of walking")
        times["killed"], times["restarted"] = services.restart("robot_agent.2")
        wait_for(
            lambda: (s := services.state(2)) is not None and s.walking,
            timeout=300,
            interval=0.2,
            what="the restarted agent walking",
        )
        times["walking"] = services.sim_time()
        services.wait_sim(times["walking"] + 10.0, "10 s of walking on the new plan")

    services, _, report = _run(tmp_path, scenario)
    assert_carried_safely(report, services.scenario)
    assert report.fsm_states_seen == {1}, report.lines()
    by_tick = {s.header.tick: s for s in report.states[2]}
    alone = [
        s.header.tick
        for s in report.states[1]
        if s.header.stamp > times["restarted"]
        and s.walking
        and not (s.header.tick in by_tick and by_tick[s.header.tick].walking)
    ]
    assert not alone, f"robot 1 walked without robot 2 on ticks {alone[:20]}"
    log = services.procs["planner"].log()
    assert "planning the last goal again" in log, log[-3000:]
