"""The in-process composition (common/loop.py) and the deployment agree tick for tick when
the MPC holds: under a user stop mid-walk and under an agent gone silent.

Each test runs ``tandem up`` (lockstep) on the default scenario, reads the run's MCAP back
and runs the composition with the same goal and the same events, then compares the truth
(both robots' CoMs, the table) of every recorded tick. A user stop reaches each agent at a
tick the bus decides: the run's states say which (``RobotState.stop_requested``), and the
composition applies it to that agent before that tick. Slow: a minute or two each.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import pytest

from common import config as cfg
from common import messages as m
from common.loop import Composition
from tests.conftest import ROOT, wait_for
from tests.deployment import Launched, read_messages

pytestmark = pytest.mark.slow


class Run(Launched):
    """``tandem up ARGS`` with a live view of its sim time."""

    def __init__(self, tmp: Path, args: list[str]) -> None:
        super().__init__(tmp, args, prefix="agree")
        bus = self.connect()
        self.keep(bus.keys.truth, m.Truth)

    def sim_time(self) -> float:
        truth = self.latest(self.key("sim/truth"))
        return -1.0 if truth is None else truth.header.stamp  # type: ignore[union-attr]

    def wait_sim(self, t: float) -> float:
        """Wait until the run's sim time is ``t`` (s) or later; returns it."""
        wait_for(lambda: self.sim_time() >= t, timeout=600, interval=0.05, what=f"sim {t} s")
        return self.sim_time()


def _assert_composition_agrees(
    run: Run, scenario: cfg.Scenario, events: dict[int, list[tuple[int, str]]] | None = None
) -> Composition:
    """Run the composition along the recorded run, applying each ``(robot, stop_requested)``
    of ``events[k]`` before tick k (a stop, or "" a resume), and compare every tick's truth."""
    path = run.mcap()
    truths = read_messages(path, run.key("sim/truth"), m.Truth)
    goals = read_messages(path, run.key("cmd/goal"), m.Goal)
    assert len(goals) == 1 and len(truths) > 600, (len(goals), len(truths))
    composition = Composition(scenario)
    composition.send_goal((goals[0].x, goals[0].y, goals[0].yaw))
    for tick, recorded in enumerate(truths):
        for robot, stop in (events or {}).get(tick, []):
            if stop:
                composition.stop(stop, [robot])
            else:
                composition.resume([robot])
        truth = composition.tick().truth
        assert truth.header.tick == recorded.header.tick == tick
        assert [r.com for r in truth.robots] == [r.com for r in recorded.robots], tick
        assert truth.table == recorded.table, tick
    return composition


def test_a_user_stop_mid_walk_and_its_resume_run_the_same_in_the_composition(
    tmp_path: Path,
) -> None:
    run = Run(tmp_path, ["--timeout", "900"])
    try:
        run.wait_sim(10.0)  # walking since ≈ 1 s
        run.zenoh("put", "-k", run.key("cmd/stop"), "-v", '{"reason": "test"}')
        stopped = run.wait_sim(run.sim_time() + 2.0)
        run.zenoh("put", "-k", run.key("cmd/resume"), "-v", "{}")
        run.wait_sim(stopped + 4.0)
    finally:
        run.close()
    path = run.mcap()
    events: dict[int, list[tuple[int, str]]] = defaultdict(list)
    for robot in (1, 2):
        states = read_messages(path, run.key(f"robot/{robot}/state"), m.RobotState)
        asked = ""
        for state in states:
            if state.stop_requested != asked:
                asked = state.stop_requested
                events[state.header.tick].append((robot, asked))
        assert [stop for t in sorted(events) for r, stop in events[t] if r == robot] == [
            "stop command: test",
            "",
        ], events
        held = [s for s in states if not s.walking and s.header.stamp > 9.0]
        assert len(held) >= 60, "the pair did not hold"
    _assert_composition_agrees(run, cfg.load_scenario(), events)


def test_an_agent_gone_silent_holds_the_same_in_the_composition(tmp_path: Path) -> None:
    """Robot 2's sensors drop out for longer than ``mpc.stale_ticks`` (a scenario fault at a
    fixed sim time), so agent 2 is silent and the MPC holds the pair until it is back."""
    scenario_path = tmp_path / "dropout.toml"
    ticks = 20
    fault = f'\n[[world.faults]]\nat_s = 10.0\nkind = "dropout"\nrobot = 2\nticks = {ticks}\n'
    scenario_path.write_text((ROOT / "scenarios" / "default.toml").read_text() + fault)
    scenario = cfg.load_scenario(scenario_path)
    assert scenario.mpc.stale_ticks < ticks
    run = Run(tmp_path, ["--scenario", str(scenario_path), "--timeout", "900"])
    try:
        run.wait_sim(16.0)
    finally:
        run.close()
    path = run.mcap()
    commands = read_messages(path, run.key("robot/1/com_cmd"), m.ComCmd)
    held = [c.header.tick for c in commands if c.safe_stop]
    assert len(held) >= ticks - scenario.mpc.stale_ticks - 1, held
    composition = _assert_composition_agrees(run, scenario)
    assert composition.supervisor.episode is None  # walking again after the hold
