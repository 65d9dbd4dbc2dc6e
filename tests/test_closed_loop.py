"""Closed-loop acceptance (issues 6 and 7) with the real MuJoCo world, via the Composition.

The Composition runs the agents, the MPC, the planner and the simulator in one process, in
the same order and with the same data as the deployment (common/loop.py),
so these are the deployment's figures without the bus.

Tolerances (why):
- goal 5 cm / 0.05 rad: issue 7's acceptance, = planner.goal_tolerance_*.
- ZMP in support ≥ 99 % of ticks per robot: issue 7 (the measured ZMP, truth, against the
  convex hull of the feet in contact; 1 % leaves room for single-tick contact switches).
- distance within the arms' range: |torso distance − L| ≤ arm.hand_range (±5 cm, the
  operational range of the hands, section 8.2.3's "≈ 5 cm").
- mass within 5 %: issue 7 / issue 6; the MPC's model mass likewise (it changes only when
  the estimate moves by mpc.mass_change_threshold = 50 g, 2 % of 2.53 kg).
- relative pose within 5 mm of the truth while walking: issue 6.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from common.config import SCENARIO_DIR, Scenario, load_scenario
from common.geometry import se2, se2_inv, se2_params, wrap_angle
from common.loop import Composition, TickRecord
from common.messages import PayloadCmd, SlipCmd

pytestmark = pytest.mark.composition  # in-process only: CI runs it beside the deployments


def _goal_error(scenario: Scenario, table: list[float]) -> tuple[float, float]:
    g = scenario.world.goal
    assert g is not None
    dyaw = abs(wrap_angle(table[2] - g.yaw))
    return math.hypot(table[0] - g.x, table[1] - g.y), dyaw


def _run_to_goal(
    scenario: Scenario, slack_s: float = 3.0, on_tick=None
) -> tuple[Composition, list[TickRecord]]:
    """Send the scenario's goal and run until the last footstep ended plus ``slack_s``."""
    c = Composition(scenario)
    g = scenario.world.goal
    assert g is not None
    plan_end = c.send_goal((g.x, g.y, g.yaw))
    ticks = math.ceil((plan_end + slack_s) / scenario.model.T)
    return c, c.run(ticks, on_tick)


def _zmp_in_support(recs: list[TickRecord]) -> np.ndarray:
    return np.array([[r.zmp_in_support for r in rec.truth.robots] for rec in recs]).mean(axis=0)


def _distance_error(scenario: Scenario, recs: list[TickRecord]) -> np.ndarray:
    com = np.array([[r.com[:2] for r in rec.truth.robots] for rec in recs])
    return np.linalg.norm(com[:, 1] - com[:, 0], axis=1) - scenario.model.L


def _check_walk(scenario: Scenario, c: Composition, recs: list[TickRecord]) -> None:
    xy, yaw = _goal_error(scenario, c.world.truth().table)
    assert xy < 0.05 and yaw < 0.05, (xy, yaw)
    assert not any(rec.truth.collision for rec in recs)
    zin = _zmp_in_support(recs)
    assert (zin >= 0.99).all(), zin
    derr = _distance_error(scenario, recs)
    assert np.abs(derr).max() <= scenario.arm.hand_range, np.abs(derr).max()


# -- default scenario (cluttered room, turn in place) ---------------------------------------


@pytest.fixture(scope="module")
def default_run() -> tuple[Scenario, Composition, list[TickRecord]]:
    s = load_scenario()
    c, recs = _run_to_goal(s)
    return s, c, recs


@pytest.mark.slow
def test_default_scenario_reaches_goal_stably(default_run) -> None:
    s, c, recs = default_run
    _check_walk(s, c, recs)
    # Synchronized walk: the pair starts at rest at its planned separation, and the FSM
    # stays in state 1 (no synchronization error) on every tick of both robots.
    states = np.array([[st.fsm_state for st in rec.states.values()] for rec in recs])
    assert (states == 1).all(), np.unique(states, return_counts=True)


@pytest.mark.slow
def test_default_scenario_slip_of_robot_2_recovers() -> None:
    s = load_scenario()
    slip_at = 42.0  # s, the pair walks along its carrying axis here (heading ≈ 1.5 rad)
    events: dict[str, float] = {}
    comp: dict[str, Composition] = {}

    def on_tick(rec: TickRecord) -> None:
        t = rec.truth.header.stamp
        st = [rec.states[i].fsm_state for i in (1, 2)]
        if t >= slip_at and "slipped" not in events:
            tr = rec.truth
            d = np.array(tr.robots[1].com[:2]) - np.array(tr.robots[0].com[:2])
            d = 0.02 * d / np.linalg.norm(d)  # 2 cm, along the carrying axis (too far)
            comp["c"].world.apply(SlipCmd(robot=2, dx=float(d[0]), dy=float(d[1])))
            events["slipped"] = t
        elif "slipped" in events:
            if "left" not in events and st != [1, 1]:
                events["left"] = t
            if "left" in events and "back" not in events and st == [1, 1]:
                events["back"] = t

    c = Composition(s)
    comp["c"] = c
    g = s.world.goal
    plan_end = c.send_goal((g.x, g.y, g.yaw))
    recs = c.run(math.ceil((plan_end + 3.0) / s.model.T), on_tick)
    assert "left" in events and events["left"] - events["slipped"] < 0.5, events
    # back in state 1 within a few steps (5 steps of gait.step_duration)
    assert "back" in events and events["back"] - events["left"] < 5 * s.gait.step_duration
    _check_walk(s, c, recs)


# -- the paper's experiments (straight walk, empty / 1.13 kg / 2.23 kg) --------------------


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper_empty", "paper_1_13kg", "paper_2_23kg"])
def test_paper_experiment_mass_estimate_and_walk(name: str) -> None:
    s = load_scenario(SCENARIO_DIR / f"{name}.toml")
    c, recs = _run_to_goal(s)
    _check_walk(s, c, recs)
    truth = recs[-1].truth.carried_mass
    est = sum(st.mass_share for st in recs[-1].states.values())
    assert est == pytest.approx(truth, rel=0.05)
    assert recs[-1].plan is not None
    assert recs[-1].plan.mass == pytest.approx(truth, rel=0.05)  # the MPC uses it


def test_payload_added_mass_estimate_within_2_s() -> None:
    """Issue 6: 1.13 kg put on the standing pair's table; estimate within 5 % after 2 s."""
    s = load_scenario(SCENARIO_DIR / "paper_empty.toml")
    c = Composition(s)
    st = s.world.start
    c.send_goal((st.x, st.y, st.yaw))  # goal = start: the pair stands on its footsteps
    c.run(60)  # 1 s standing
    c.world.apply(PayloadCmd(mass=1.13))
    recs = c.run(round(2.0 / s.model.T))
    truth = recs[-1].truth.carried_mass
    est = sum(st.mass_share for st in recs[-1].states.values())
    assert truth == pytest.approx(1.43)
    assert est == pytest.approx(truth, rel=0.05)


def test_relative_pose_estimate_while_walking() -> None:
    """Issue 6: the relative pose through the table (eq. 22) within 5 mm of the truth."""
    s = load_scenario(SCENARIO_DIR / "paper_empty.toml")
    c = Composition(s)
    g = s.world.goal
    c.send_goal((g.x, g.y, g.yaw))
    recs = c.run(600)  # 10 s, walking from 1.1 s on
    errs = []
    for rec in recs[120:]:
        r1, r2 = rec.truth.robots
        T1 = se2(r1.com[0], r1.com[1], r1.yaw)
        T2 = se2(r2.com[0], r2.com[1], r2.yaw)
        true = se2_params(se2_inv(T1) @ T2)
        est = rec.states[1].relative_pose
        errs.append(math.hypot(est[0] - true[0], est[1] - true[1]))
    assert max(errs) < 0.005, max(errs)
    assert any(rec.states[1].walking for rec in recs[120:])
