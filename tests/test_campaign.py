"""``tandem campaign`` (issue 17): sampling, one trial, scoring, the files, replay, engines.

Real composition and real MuJoCo throughout. The default suite runs a few short trials and
plans L-turn rooms (no walks); the ``slow`` ones run the CI smoke campaign (30 trials, 2
workers), one L-turn trial, the Ray engine against a ``ray start --head`` cluster, and one
replay as a full deployment.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from collections.abc import Iterator
from pathlib import Path

import msgspec
import numpy as np
import pytest

from campaign import command, report
from campaign.outcome import FAILURE_CLASSES, Outcome, failures
from campaign.replay import write_trial_scenario
from campaign.sample import _draw_world, plan_end, sample_trial
from campaign.spec import CAMPAIGN_DIR, load_spec
from campaign.stats import summarize, wilson_interval
from campaign.toml_out import dumps
from campaign.trial import TrialResult, run_trial
from common.config import Box, ConfigError, load_scenario
from common.geometry import wrap_angle
from common.net import free_port, port_open
from common.world_map import WorldMap, system_footprint
from services.planner.errors import PlanningError

ROOT = CAMPAIGN_DIR.parent
SMOKE = CAMPAIGN_DIR / "smoke.toml"
SMOKE_RATE_MEASURED = 30 / 30
"""The smoke campaign's success rate measured on 2026-12-17 (campaign seed 0, 2 workers, on
the controllers that step a slip's offset back along the axis): every trial succeeds. On
2026-12-16 it was 28 / 30 (trials 19 and 21 exceeded the arms' range after a 1.6 and a
1.4 cm slip of robot 2)."""
SMOKE_RATE_MARGIN = 0.1
"""Allowed drop below the measured rate: 3 of 30 trials. The trials are deterministic, so
the rate moves only when behaviour changes; the margin lets a deliberate controller change
move a trial or two either way without editing this test, and catches a regression."""


@pytest.fixture(scope="module")
def short_spec():
    """The smoke spec with even shorter walks and a slip, a push and a dropout in each."""
    spec = load_spec(SMOKE)
    route = msgspec.structs.replace(spec.route, distance=(0.1, 0.15), max_plan_s=15.0)
    f = spec.faults
    faults = msgspec.structs.replace(
        f,
        slip=msgspec.structs.replace(f.slip, count=(1, 1)),
        push=msgspec.structs.replace(f.push, count=(1, 1)),
        dropout=msgspec.structs.replace(f.dropout, count=(1, 1)),
    )
    return msgspec.structs.replace(spec, route=route, faults=faults, settle_s=1.0)


@pytest.fixture(scope="module")
def two_results(short_spec):
    return [run_trial(short_spec, 7, seed) for seed in (0, 1)]


def test_sampling_is_a_pure_function_of_the_campaign_and_trial_seeds(short_spec) -> None:
    a = sample_trial(short_spec, 7, 3)
    b = sample_trial(short_spec, 7, 3)
    assert a.scenario == b.scenario and a.params == b.params
    other_trial = sample_trial(short_spec, 7, 4)
    other_campaign = sample_trial(short_spec, 8, 3)
    assert other_trial.params != a.params
    assert other_campaign.params != a.params
    kinds = sorted(f.kind for f in a.scenario.world.faults)
    assert kinds == ["dropout", "push", "slip"]
    # The model knows the table, not the payload; the hands stay at the table's ends.
    s = a.scenario
    assert s.model.m0 == s.world.table.mass
    assert pytest.approx(s.world.table.length + 0.2) == s.model.L


def test_a_trial_run_twice_gives_the_identical_row(short_spec, two_results) -> None:
    again = run_trial(short_spec, 7, 0)
    assert again.row == two_results[0].row
    assert again.margin_series == two_results[0].margin_series
    assert two_results[0].row["exception"] == ""
    assert two_results[0].row["ticks"] > 0


def test_the_wilson_interval_matches_the_closed_form() -> None:
    lo, hi = wilson_interval(8, 10)
    assert (lo, hi) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def _good() -> Outcome:
    return Outcome(
        goal_error_m=0.01,
        goal_error_rad=0.01,
        zmp_in_support=(1.0, 0.995),
        zmp_margin_min=(0.02, 0.01),
        collision_ticks=0,
        distance_error_max=0.03,
        fsm_states=(1, 4),
        fsm_final=(1, 1),
        ticks=100,
    )


def test_failure_classes_of_a_hand_built_outcome() -> None:
    s = load_scenario()
    assert failures(s, _good()) == []
    bad = _good()
    bad.goal_error_rad = 0.2  # heading off: goal missed
    bad.zmp_in_support = (1.0, 0.98)  # robot 2 below 99 %
    bad.collision_ticks = 3
    bad.distance_error_max = 2 * s.arm.hand_range + 0.001
    bad.fsm_final = (1, 4)
    assert failures(s, bad) == list(FAILURE_CLASSES[:5])
    raised = _good()
    raised.exception = "MpcSolveError: infeasible"
    assert failures(s, raised) == ["exception"]
    assert failures(s, Outcome()) != []  # nothing measured is not a success


def test_the_table_and_summaries_read_back(tmp_path, short_spec, two_results) -> None:
    # A hand-made failing row beside the two real ones.
    fake = dict(two_results[1].row, trial_seed=9, success=0, failures="collision;fsm_stuck")
    fake["first_failure"] = "collision"
    worst = command.Worst()
    for result in [*two_results, TrialResult(fake, [])]:
        worst.offer(result)
    rows = [two_results[0].row, two_results[1].row, fake]
    summary = command.write_outputs(
        tmp_path, short_spec, 7, rows, worst.series(), {"engine": "local"}, True
    )
    rows = report.read_rows(tmp_path / report.TRIALS_CSV)
    assert [r["trial_seed"] for r in rows] == [0, 1, 9]
    for got, want in zip(rows, [two_results[0].row, two_results[1].row, fake], strict=True):
        assert {k: str(v) for k, v in got.items()} == {k: report._cell(v) for k, v in want.items()}
        for k, v in want.items():  # floats exactly
            if isinstance(v, float) and not math.isnan(v):
                assert got[k] == v
    back = json.loads((tmp_path / report.SUMMARY_JSON).read_text())
    assert back == json.loads(json.dumps(summary))
    assert back["trials"] == 3 and back["failures"]["collision"]["seeds"] == [9]
    assert back["failures"]["fsm_stuck"] == {"count": 1, "first": 0, "seeds": [9]}
    md = (tmp_path / report.SUMMARY_MD).read_text()
    assert "| collision | 1 | 1 | 9 |" in md
    assert (tmp_path / "success_by_parameter.png").stat().st_size > 0
    assert (tmp_path / "worst_zmp_margins.png").stat().st_size > 0
    assert set(json.loads((tmp_path / "worst_margins.json").read_text())) == {"0", "1"}


def test_only_the_worst_trials_margin_series_are_kept() -> None:
    worst = command.Worst()
    for seed, margin in enumerate([0.03, -0.01, 0.02, 0.05, 0.0, 0.01, 0.04]):
        row = {"trial_seed": seed, "zmp_margin_min_1": margin, "zmp_margin_min_2": 0.1}
        worst.offer(TrialResult(row, [margin]))
    assert list(worst.series()) == [1, 4, 5, 2, 0]  # smallest minimum margin first


def test_summarize_counts_every_class_and_the_first_class_once() -> None:
    rows = [
        {"trial_seed": 0, "success": 1, "failures": "", "first_failure": ""},
        {
            "trial_seed": 1,
            "success": 0,
            "failures": "goal_missed;fsm_stuck",
            "first_failure": "goal_missed",
        },
        {"trial_seed": 2, "success": 0, "failures": "fsm_stuck", "first_failure": "fsm_stuck"},
    ]
    s = summarize(rows)
    assert s["success_rate"] == pytest.approx(1 / 3)
    assert s["failures"]["fsm_stuck"] == {"count": 2, "first": 1, "seeds": [1, 2]}
    assert s["failures"]["goal_missed"] == {"count": 1, "first": 1, "seeds": [1]}


def test_replay_writes_the_trials_scenario_with_its_faults(tmp_path, short_spec) -> None:
    path = write_trial_scenario(short_spec, 7, 3, tmp_path)
    loaded = load_scenario(path)
    assert loaded == sample_trial(short_spec, 7, 3).scenario
    assert len(tomllib.loads(path.read_text())["world"]["faults"]) == 3


def test_a_resumed_campaign_keeps_the_journaled_trials_and_runs_the_rest(
    tmp_path, short_spec
) -> None:
    spec_path, out = tmp_path / "short.toml", tmp_path / "out"
    spec_path.write_text(dumps(msgspec.to_builtins(short_spec)))
    base = [str(spec_path), "--seed", "7", "--out", str(out), "--no-plot"]
    assert command.main([*base, "--trials", "1"]) == 0
    first = (out / report.TRIALS_CSV).read_text()
    assert command.main([*base, "--trials", "2", "--resume"]) == 0
    summary = json.loads((out / report.SUMMARY_JSON).read_text())
    assert summary["trials"] == 2 and summary["resumed_trials"] == 1
    rows = (out / report.TRIALS_CSV).read_text().splitlines()
    assert rows[:2] == first.splitlines()  # header and trial 0, as the first run wrote them
    assert len(command.read_journal(out / command.JOURNAL)) == 2


def test_a_spec_with_a_reversed_range_or_an_unknown_key_is_refused(tmp_path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[load]\npayload = [2.0, 1.0]\n")
    with pytest.raises(ConfigError, match="payload"):
        load_spec(bad)
    bad.write_text("[load]\npayload = [0.0, 3.0]\n")  # above the paper's 2.23 kg
    with pytest.raises(ConfigError, match="payload"):
        load_spec(bad)
    bad.write_text("[room]\nsize = [2.0, 3.0]\n")
    with pytest.raises(ConfigError, match="size"):
        load_spec(bad)
    bad.write_text("[room]\nl_turn_width = [0.8, 1.0]\nl_turn_leg = [0.9, 1.2]\n")
    with pytest.raises(ConfigError, match="l_turn_leg"):  # the straight route could miss
        load_spec(bad)
    for name in ("smoke", "standard", "l_turn"):
        load_spec(CAMPAIGN_DIR / f"{name}.toml")


# -- L-turn rooms (campaign/l_turn.py): geometry and the planner's acceptance, no walks -------

L_TURN = CAMPAIGN_DIR / "l_turn.toml"
L_TURN_SEEDS = range(12)
"""Draws (generator [1000, seed]) the acceptance test plans: about 1 s of planning each."""
L_TURN_ACCEPTED_MIN = 0.7
"""Share of L-turn draws the planner must accept within route.l_turn_max_plan_s (issue 17);
200 draws (generator [1000, 0…199]) accept 194 (docs/robustness.md, "L-turn rooms")."""


def _l_turn_draws(seeds: range) -> list:
    spec = load_spec(L_TURN)
    base = load_scenario()
    return [_draw_world(np.random.default_rng([1000, seed]), spec, base)[0] for seed in seeds]


def _inside_box(box: Box, x: float, y: float) -> bool:
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    u, v = c * (x - box.x) + s * (y - box.y), -s * (x - box.x) + c * (y - box.y)
    return abs(u) <= 0.5 * box.size_x and abs(v) <= 0.5 * box.size_y


def test_an_l_turn_room_blocks_the_straight_route_and_clears_start_and_goal() -> None:
    for s in _l_turn_draws(range(40)):
        w = s.world
        (block,) = w.obstacles
        start, goal = w.start, w.goal
        assert goal is not None
        # The straight line start → goal crosses the block; the route turns by about 90°.
        line = [(start.x + k / 200 * (goal.x - start.x), start.y + k / 200 * (goal.y - start.y))
                for k in range(201)]  # fmt: skip
        assert any(_inside_box(block, x, y) for x, y in line)
        turn = abs(wrap_angle(goal.yaw - start.yaw))
        assert abs(turn - 0.5 * math.pi) <= 0.2 + 1e-9
        # Both robots' bodies and feet and the table keep the planner's margin at start and
        # goal (the map: every obstacle and the border inflated by planner.safety_margin).
        wm = WorldMap.from_scenario(s)
        g, half = s.gait, 0.5 * s.model.L
        for pose in (start, goal):
            assert not wm.footprint_collides(system_footprint(s), (pose.x, pose.y, pose.yaw))
            c, sn = math.cos(pose.yaw), math.sin(pose.yaw)
            for along in (-half, half):
                for side in (-0.5, 0.5):
                    across = side * g.foot_separation
                    x = pose.x + c * along - sn * across
                    y = pose.y + sn * along + c * across
                    assert not wm.foot_collides(x, y, pose.yaw, g.foot_length, g.foot_width)


def test_the_planner_accepts_most_l_turn_draws() -> None:
    spec = load_spec(L_TURN)
    accepted = 0
    for s in _l_turn_draws(L_TURN_SEEDS):
        with contextlib.suppress(PlanningError):
            accepted += plan_end(s) <= spec.route.l_turn_max_plan_s
    assert accepted >= L_TURN_ACCEPTED_MIN * len(L_TURN_SEEDS), accepted


def test_l_turn_rooms_change_no_other_trial() -> None:
    """A trial that is no L-turn makes the same draws whatever the L-turn rooms are; one
    that is an L-turn re-draws L-turn rooms only."""
    spec = load_spec(CAMPAIGN_DIR / "standard.toml")
    other = msgspec.structs.replace(
        spec,
        room=msgspec.structs.replace(spec.room, l_turn_width=(0.6, 0.65), l_turn_leg=(1.2, 1.3)),
    )
    a, b = sample_trial(spec, 0, 0), sample_trial(other, 0, 0)  # 7 re-draws, the 2nd an L-turn
    assert a.params["l_turn"] == 0.0 and a.params["redraws"] == 7
    assert a.params == b.params and a.scenario == b.scenario
    lt = sample_trial(spec, 0, 1)
    assert lt.params["l_turn"] == 1.0 and lt.params["corridor"] == 0.0
    assert len(lt.scenario.world.obstacles) == 1
    # An L-turn trial's re-draw is an L-turn room even where that draw drew none.
    first, params = _draw_world(np.random.default_rng([0, 0]), spec, load_scenario(), True)
    assert params["l_turn"] == 1.0 and params["l_turn_width"] > 0.0
    assert len(first.world.obstacles) == 1


# -- slow: the CI smoke campaign, an L-turn walk, the Ray engine, a replay as a deployment -----


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT)}


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_smoke_campaign_success_rate_does_not_drop(tmp_path) -> None:
    out = tmp_path / "smoke"
    argv = [str(SMOKE), "--trials", "30", "--workers", "2", "--out", str(out), "--no-plot"]
    assert command.main(argv) == 0
    summary = json.loads((out / report.SUMMARY_JSON).read_text())
    assert summary["trials"] == 30
    assert summary["success_rate"] >= SMOKE_RATE_MEASURED - SMOKE_RATE_MARGIN, summary


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_an_l_turn_trial_turns_the_corner() -> None:
    """Trial 0 of campaigns/l_turn.toml (campaign seed 0): the pair carries the table round
    the corner to its goal, touching nothing (docs/robustness.md, "L-turn rooms")."""
    row = run_trial(load_spec(L_TURN), 0, 0).row
    assert row["l_turn"] == 1.0 and row["collision_ticks"] == 0
    assert row["success"] == 1, row["failures"]


def _ray_cli() -> str:
    ray = shutil.which("ray", path=os.path.dirname(sys.executable))
    if ray is None:
        pytest.skip("ray is not installed (pip install -e .[dev])")
    return ray


@contextlib.contextmanager
def _ray_head(ray: str, port: int, env: dict[str, str]) -> Iterator[None]:
    """``ray start --head --block`` on 127.0.0.1:port in its own process group and a short
    temp dir (Ray's socket paths must stay under 108 characters). Teardown ends that group
    only (SIGTERM, then SIGKILL): ``ray stop`` would end every Ray on the machine."""
    tmp = tempfile.mkdtemp(prefix="tray", dir="/tmp")
    argv = [
        ray, "start", "--head", "--block", f"--port={port}", "--node-ip-address=127.0.0.1",
        "--num-cpus=2", "--include-dashboard=false", f"--temp-dir={tmp}",
    ]  # fmt: skip
    log = open(os.path.join(tmp, "ray-start.log"), "wb")  # noqa: SIM115
    head = subprocess.Popen(argv, env=env, cwd=tmp, stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)  # fmt: skip
    try:
        deadline = time.monotonic() + 120.0
        while not port_open(port):
            assert head.poll() is None, Path(log.name).read_text(errors="replace")
            assert time.monotonic() < deadline, "ray start --head did not listen in 120 s"
            time.sleep(0.5)
        yield
    finally:
        for sig, wait in ((signal.SIGTERM, 60.0), (signal.SIGKILL, 30.0)):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(head.pid, sig)
            try:
                head.wait(wait)
                break
            except subprocess.TimeoutExpired:
                continue
        log.close()
        shutil.rmtree(tmp, ignore_errors=True)


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_the_ray_engine_gives_the_local_engines_rows(tmp_path) -> None:
    ray = _ray_cli()
    port = free_port()
    # Ray's token authentication (on by default for a local cluster): the head and the
    # campaign's driver share one token.
    env = {**_env(), "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32)}
    with _ray_head(ray, port, env):
        ray_out, local_out = tmp_path / "ray-out", tmp_path / "local-out"
        common = [str(SMOKE), "--trials", "4", "--no-plot"]
        cli = [sys.executable, "-m", "common.cli", "campaign", *common]
        subprocess.run(
            [*cli, "--engine", "ray", "--address", f"127.0.0.1:{port}", "--out", str(ray_out)],
            env=env, cwd=ROOT, check=True, timeout=600,
        )  # fmt: skip
    assert command.main([*common, "--workers", "2", "--out", str(local_out)]) == 0
    got = (ray_out / report.TRIALS_CSV).read_text()
    assert got == (local_out / report.TRIALS_CSV).read_text()
    assert len(report.read_rows(ray_out / report.TRIALS_CSV)) == 4


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_a_replayed_trial_runs_as_a_recorded_deployment(tmp_path, short_spec) -> None:
    spec_path = tmp_path / "short.toml"
    spec_path.write_text(dumps(msgspec.to_builtins(short_spec)))
    out = tmp_path / "replay"
    argv = [sys.executable, "-m", "common.cli", "campaign", str(spec_path), "--seed", "7"]
    argv += ["--replay", "0", "--out", str(out), "--", "--port", str(free_port()), "--quiet"]
    subprocess.run(argv, env=_env(), cwd=ROOT, check=True, timeout=600)
    assert load_scenario(out / "smoke-7-0.toml").world.faults
    assert list(out.rglob("*.mcap"))
