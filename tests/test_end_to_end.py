"""The paper's task end to end: real processes, a real router, lockstep, read back from MCAP.

Each test runs ``tandem up`` (the launcher) as a person would, possibly pokes it with the real
``zenoh`` CLI mid-walk, and judges the run from its recorded MCAP
(:func:`services.recorder.analysis.analyse`). Slow: minutes each.
"""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from common import config as cfg
from common import messages as m
from common.loop import Composition
from services.recorder.analysis import RunReport, analyse
from services.recorder.reading import iter_run
from tests.conftest import ROOT, wait_for
from tests.deployment import Launched, assert_transport_ok, read_messages
from tests.rrd import read_rrd
from tests.test_behaviour_fixtures import assert_recorded_truth_matches_the_fixture

pytestmark = pytest.mark.slow
SCENARIOS = ROOT / "scenarios"
EXPECTED_KEYS = (
    "sim/clock",
    "sim/truth",
    "robot/1/sensors",
    "robot/2/sensors",
    "robot/1/state",
    "robot/2/state",
    "robot/1/footsteps",
    "robot/2/footsteps",
    "robot/1/arm_cmd",
    "robot/2/arm_cmd",
    "robot/1/com_cmd",
    "robot/2/com_cmd",
    "mpc/plan",
    "planner/path",
    "planner/footsteps",
    "cmd/goal",
)


class Run(Launched):
    """``tandem up ARGS`` with a live view of its truth."""

    def __init__(self, tmp: Path, args: list[str]) -> None:
        super().__init__(tmp, args, prefix="e2e")

    def watch(self) -> None:
        bus = self.connect()
        self.keep(bus.keys.truth, m.Truth)

    @property
    def truth(self) -> m.Truth | None:
        return self.latest(self.key("sim/truth"))  # type: ignore[return-value]

    def sim_time(self) -> float:
        truth = self.truth
        return -1.0 if truth is None else truth.header.stamp


@pytest.fixture(scope="module")
def default_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Run, int]:
    run = Run(tmp_path_factory.mktemp("default"), ["--exit-on-goal", "--timeout", "900"])
    return run, run.wait(960)


def test_default_scenario_reaches_the_goal_safely_and_records_everything(default_run) -> None:
    run, status = default_run
    assert status == 0, run.log()[-4000:]
    scenario = cfg.load_scenario()
    report = analyse(run.mcap())
    assert_transport_ok(report, scenario)
    for key in EXPECTED_KEYS:
        assert report.keys.get(f"{run.root}/{key}", 0) > 0, f"{key} not recorded"
    assert report.lost == 0
    assert not report.truncated


def test_the_run_converts_to_rrd_that_rerun_verifies(default_run, tmp_path: Path) -> None:
    run, _ = default_run
    rrd = tmp_path / "run.rrd"
    subprocess.run(
        [sys.executable, "-m", "services.recorder.replay", str(run.mcap()), "--rrd", str(rrd)],
        cwd=ROOT,
        check=True,
        timeout=600,
        capture_output=True,
    )
    verify = subprocess.run(
        [str(Path(sys.executable).with_name("rerun")), "rrd", "verify", str(rrd)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert verify.returncode == 0, verify.stdout + verify.stderr
    # And it holds the run: the table drawn at every recorded truth, ending where it ended.
    truths = [
        m.decode(r.payload, m.Truth) for r in iter_run(run.mcap()) if r.key.endswith("/sim/truth")
    ]
    table = read_rrd(rrd)["/world/table"]
    assert table.sim_time_s == pytest.approx([t.header.stamp for t in truths], abs=1e-9)
    assert table.columns["Boxes3D:centers"][-1][0][:2] == pytest.approx(
        truths[-1].table[:2], abs=1e-5
    )


def test_same_scenario_twice_gives_identical_truth(default_run) -> None:
    """Today's deployment gives the truth recorded in the fixture on another day, on
    another machine (tests/test_behaviour_fixtures.py), on every tick."""
    run, _ = default_run
    assert_recorded_truth_matches_the_fixture(
        read_messages(run.mcap(), run.key("sim/truth"), m.Truth)
    )


def test_the_deployment_runs_exactly_the_in_process_composition(default_run) -> None:
    """Same controllers, same order, same data: the bus changes nothing, tick for tick.

    The composition (common/loop.py) is what the closed-loop tests and the
    deployment benchmark's peer run; this pins that they stand for the deployment. It also
    covers the start the composition shares with it: the plan takes effect
    ``fsm.plan_apply_delay`` after its stamp and the MPC stands until then.
    """
    run, _ = default_run
    report = analyse(run.mcap(), keep=True)
    composition = Composition(cfg.load_scenario())
    goal = report.goal
    assert goal is not None
    composition.send_goal(goal)
    for tick, recorded in enumerate(report.truth):
        truth = composition.tick().truth
        assert truth.header.tick == recorded.header.tick == tick
        assert [r.com for r in truth.robots] == [r.com for r in recorded.robots], tick
        assert truth.table == recorded.table, tick
    assert report.fsm_states_seen == {1}, report.lines()  # in sync from the first tick


def test_heavy_payload_mass_estimate_converges_and_the_mpc_uses_it(tmp_path: Path) -> None:
    scenario_path = SCENARIOS / "paper_2_23kg.toml"
    scenario = cfg.load_scenario(scenario_path)
    run = Run(tmp_path, ["--scenario", str(scenario_path), "--exit-on-goal", "--timeout", "600"])
    status = run.wait(700)
    assert status == 0, run.log()[-4000:]
    report = analyse(run.mcap(), keep=True)
    true_mass = scenario.world.table.mass + scenario.world.payload
    assert abs(report.mass_estimate - true_mass) <= 0.05 * true_mass, report.lines()
    assert abs(report.mpc_mass - true_mass) <= 0.05 * true_mass, report.lines()
    assert_transport_ok(report, scenario)


def test_slip_injected_with_the_cli_mid_walk_is_recovered_and_the_goal_reached(
    tmp_path: Path,
) -> None:
    scenario = cfg.load_scenario()
    run = Run(tmp_path, ["--exit-on-goal", "--timeout", "900"])
    run.watch()
    wait_for(lambda: run.sim_time() >= 8.0, timeout=300, interval=0.2, what="8 s of walking")
    slip_at = run.sim_time()
    run.zenoh("put", "-k", f"{run.root}/cmd/sim/slip", "-v", '{"robot": 2, "dx": 0.02}')
    status = run.wait(960)
    assert status == 0, run.log()[-4000:]
    report = analyse(run.mcap(), keep=True)
    assert_transport_ok(report, scenario)
    after = [s for s in report.states[1] if s.header.stamp > slip_at]
    left = next(i for i, s in enumerate(after) if s.fsm_state != 1)  # the FSM reacts
    back = next(i for i, s in enumerate(after[left:]) if s.fsm_state == 1)
    recovery_s = after[left + back].header.stamp - after[left].header.stamp
    steps = recovery_s / scenario.gait.step_duration
    assert steps <= 6, f"RP_err back to state 1 after {steps:.1f} steps"
    # The rest of issue 17's acceptance, from the recording: both FSMs in state 1 from a
    # second after robot 1's is back on (each judges its own RP_err), the ZMP in support on
    # every tick, no collision, the goal within 5 cm and 0.05 rad.
    back_at = after[left + back].header.stamp
    for robot in (1, 2):
        late = [s.fsm_state for s in report.states[robot] if s.header.stamp > back_at + 1.0]
        assert late and set(late) == {1}, (robot, sorted(set(late)))
    assert report.zmp_in_support_ratio == 1.0, report.lines()
    assert report.collision_ticks == 0, report.lines()
    assert report.reached(0.05, 0.05), report.lines()


def test_stop_and_resume_with_the_cli_after_a_minute_of_walking_keep_the_pair_in_sync(
    tmp_path: Path,
) -> None:
    """By then each robot's odometry has drifted its own way by ≈ 2.5 cm: the resume must
    continue from where the pair was held, not step the commands to the readings."""
    scenario = cfg.load_scenario()
    run = Run(tmp_path, ["--exit-on-goal", "--timeout", "900"])
    run.watch()
    wait_for(lambda: run.sim_time() >= 60.0, timeout=300, interval=0.2, what="60 s of walking")
    run.zenoh("put", "-k", f"{run.root}/cmd/stop", "-v", '{"reason": "test"}')
    stopped_at = run.sim_time()
    wait_for(lambda: run.sim_time() >= stopped_at + 3.0, timeout=60, what="3 s of holding")
    resumed_at = run.sim_time()
    run.zenoh("put", "-k", f"{run.root}/cmd/resume", "-v", "{}")
    status = run.wait(960)
    assert status == 0, run.log()[-4000:]
    report = analyse(run.mcap(), keep=True)
    assert_transport_ok(report, scenario)
    held = [
        s for s in report.states[1] if stopped_at < s.header.stamp < resumed_at and not s.walking
    ]
    assert len(held) >= 60, "the pair did not hold"
    assert report.fsm_states_seen == {1}, report.lines()


def _kill_9_mid_walk(tmp_path: Path, service: str) -> tuple[Run, RunReport]:
    """``kill -9`` of ``service`` just after a landing, then the launcher's end; checks what
    holds for any victim: the launcher names it, nothing else crashed, the file is whole."""
    run = Run(tmp_path, ["--timeout", "600"])
    run.watch()
    # Kill just after a landing (6.32 s; the other foot lifts at 6.50 s): the case where
    # halting at the next landing took a whole step (0.6 s). In double support the partner
    # now halts at once; with a foot in the air it lands it first (at most 0.42 s).
    wait_for(lambda: run.sim_time() >= 6.35, timeout=300, interval=0.005, what="6 s of walking")
    os.kill(run.pid_of(service), signal.SIGKILL)
    status = run.wait(300)
    log = run.log()
    assert status == 1
    assert f"SERVICE DIED: {service}" in log
    codes = dict(re.findall(r"(\S+)=(-?\d+)", log.split("exit status: ")[-1].splitlines()[0]))
    assert codes.pop(service) == "-9"
    assert set(codes.values()) == {"0"}, codes  # nothing else crashed
    report = analyse(run.mcap(), keep=True)
    assert report.lost == 0 and not report.truncated  # the recorder finished its file
    return run, report


def test_kill_9_of_an_agent_stops_the_others_safely_and_keeps_the_record(tmp_path: Path) -> None:
    run, report = _kill_9_mid_walk(tmp_path, "robot_agent.2")
    died_at = report.states[2][-1].header.stamp
    plans = read_messages(run.mcap(), f"{run.root}/robot/1/com_cmd", m.ComCmd)
    stopped = [c.header.stamp for c in plans if c.safe_stop and c.header.stamp > died_at]
    assert stopped and stopped[0] - died_at <= 0.5, "MPC did not safe-stop within 0.5 s"
    partner = [s for s in report.states[1] if s.header.stamp > died_at]
    halted = next(s.header.stamp for s in partner if not s.walking)
    assert halted - died_at <= 0.5, f"robot 1 still walking {halted - died_at:.2f} s later"
    assert "partner" in next(s.reason for s in partner if not s.walking)
    # Both robots, the one without its agent landing its step too (SimWorld.end_steps).
    after = [t for t in report.truth if t.header.stamp > died_at]
    outside = [
        (t.header.tick, i + 1)
        for t in after
        for i, r in enumerate(t.robots)
        if not r.zmp_in_support
    ]
    assert not outside, f"ZMP outside the support polygon (tick, robot): {outside}"


def test_kill_9_of_the_mpc_stops_both_robots_on_the_same_tick_with_the_zmp_in_support(
    tmp_path: Path,
) -> None:
    """Nothing moves the CoMs once the MPC is gone; robots walking on would step away from
    them: before the agents watched the MPC, the ZMP left the support polygon on 251 of the
    325 ticks that followed, until the launcher had stopped everything."""
    run, report = _kill_9_mid_walk(tmp_path, "central_mpc")
    died_at = read_messages(run.mcap(), f"{run.root}/robot/1/com_cmd", m.ComCmd)[-1].header.stamp
    halted: dict[int, m.RobotState] = {}
    for robot in (1, 2):
        after = [s for s in report.states[robot] if s.header.stamp > died_at]
        first = next((s for s in after if not s.walking), None)
        assert first is not None, f"robot {robot} walked on without the MPC"
        assert "central MPC" in first.reason, first.reason
        assert not any(s.walking for s in after if s.header.stamp >= first.header.stamp)
        halted[robot] = first
    assert halted[1].header.tick == halted[2].header.tick, "the robots halted on different ticks"
    delay = halted[1].header.stamp - died_at
    assert delay <= 0.5, f"still walking {delay:.2f} s after the MPC's last command"
    after = [t for t in report.truth if t.header.stamp > died_at]
    assert after[-1].header.stamp - died_at >= 1.0, "the simulator stopped with the MPC"
    outside = [t.header.tick for t in after if not all(r.zmp_in_support for r in t.robots)]
    assert not outside, f"ZMP outside the support polygon on ticks {outside}"


def test_relative_pose_estimate_is_within_5_mm_of_truth_while_walking(default_run) -> None:
    run, _ = default_run
    report = analyse(run.mcap(), keep=True)
    truth_by_tick = {t.header.tick: t for t in report.truth}
    errors = []
    for state in report.states[1]:
        truth = truth_by_tick.get(state.header.tick)
        if truth is None or not state.walking:
            continue
        c1, c2 = truth.robots[0].com, truth.robots[1].com
        yaw1 = truth.robots[0].yaw
        dx, dy = c2[0] - c1[0], c2[1] - c1[1]
        true_rel = (
            math.cos(yaw1) * dx + math.sin(yaw1) * dy,
            -math.sin(yaw1) * dx + math.cos(yaw1) * dy,
        )
        est = state.relative_pose
        errors.append(math.hypot(est[0] - true_rel[0], est[1] - true_rel[1]))
    assert len(errors) > 600
    assert max(errors) <= 0.005, f"worst relative pose error {max(errors) * 1000:.1f} mm"


def test_added_payload_is_estimated_within_5_percent_in_2_s(tmp_path: Path) -> None:
    scenario = cfg.load_scenario()
    run = Run(tmp_path, ["--timeout", "600"])
    run.watch()
    wait_for(lambda: run.sim_time() >= 3.0, timeout=300, interval=0.2, what="3 s of sim")
    run.zenoh("put", "-k", f"{run.root}/cmd/sim/payload", "-v", '{"mass": 1.13}')
    wait_for(
        lambda: run.truth is not None and run.truth.payload == 1.13,
        timeout=60,
        what="payload applied",
    )
    seen_at = run.sim_time()
    wait_for(lambda: run.sim_time() >= seen_at + 4.0, timeout=300, what="4 s more")
    run.proc.send_signal(signal.SIGINT)
    run.wait(120)
    report = analyse(run.mcap(), keep=True)
    added_at = next(t.header.stamp for t in report.truth if t.payload == 1.13)
    true_total = scenario.world.table.mass + 1.13
    shares: dict[int, float] = {}
    converged_at = None
    for s in sorted(report.states[1] + report.states[2], key=lambda s: s.header.stamp):
        shares[s.robot] = s.mass_share
        if s.header.stamp >= added_at and len(shares) == 2:
            if abs(sum(shares.values()) - true_total) <= 0.05 * true_total:
                converged_at = converged_at or s.header.stamp
            else:
                converged_at = None
    assert converged_at is not None, f"estimate {sum(shares.values()):.3f} vs {true_total:.3f} kg"
    assert converged_at - added_at <= 2.0, f"converged after {converged_at - added_at:.2f} s"
