"""RobotAgent: one tick end to end on synthetic sensors (no bus, no simulator truth)."""

import msgspec
import numpy as np
import pytest

from common.config import load_scenario
from common.messages import RobotState, Sensors, decode, encode, header
from common.pair import robot_pose
from services.robot_agent.agent import RobotAgent
from services.robot_agent.kinematics import ArmModel
from tests.test_agent_schedule import nominal

DT = 1.0 / 60.0


@pytest.fixture(scope="module")
def arm():
    return ArmModel.from_mjcf()


def sensors(robot, tick, arm, odom):
    q = dict.fromkeys(arm.joint_names, 0.0)
    return Sensors(
        header=header(tick * DT, tick, "simulator", tick),
        robot=robot,
        joint_positions=q,
        motor_position_errors=dict.fromkeys(arm.joint_names, 0.0),
        imu_acc=[0.0, 0.0, 9.81],
        imu_gyro=[0.0, 0.0, 0.0],
        odometry=list(odom),
        foot_forces={"left": 25.0, "right": 25.0},
        rest_delta_xc=0.0,  # the MPC's plan for a table the hands do not feel: lean 0
    )


def make_pair(arm):
    sc = load_scenario()
    agents = {i: RobotAgent(i, sc, arm=arm, collides=lambda x, y, yaw: False) for i in (1, 2)}
    for i in (1, 2):
        agents[i].set_footsteps(nominal(robot=i), stamp=0.0)
    table = (sc.world.start.x, sc.world.start.y, sc.world.start.yaw)
    odom = {i: robot_pose(table, sc.model.L, i) for i in (1, 2)}
    return sc, agents, odom


def test_agents_walk_in_sync_and_messages_round_trip(arm):
    sc, agents, odom = make_pair(arm)
    last: dict[int, RobotState | None] = {1: None, 2: None}
    for tick in range(90):
        out = {i: agents[i].step(sensors(i, tick, arm, odom[i]), last[3 - i]) for i in (1, 2)}
        last = {i: out[i].state for i in (1, 2)}
    for i in (1, 2):
        st = out[i].state
        assert st.walking and st.reason == "" and st.fsm_state == 1
        assert st.rp_error == pytest.approx([0.0, 0.0], abs=1e-9)
        # Nominal arms: the partner sits L ahead (robot 2 facing back), eq. 22.
        assert st.relative_pose[:2] == pytest.approx([sc.model.L, 0.0], abs=1e-9)
        assert decode(encode(st), RobotState) == st
        assert set(out[i].arm_cmd.joint_targets) == set(arm.joint_names)
        assert out[i].footsteps.steps[0].t_start == pytest.approx(
            out[3 - i].footsteps.steps[0].t_start
        )


def test_partner_silent_stops_walking_holds_arms_and_resumes(arm):
    _, agents, odom = make_pair(arm)
    a = agents[1]
    partner = None
    for tick in range(60):
        partner = agents[2].step(sensors(2, tick, arm, odom[2]), None).state
        out = a.step(sensors(1, tick, arm, odom[1]), partner)
    assert out.state.walking
    targets = dict(out.arm_cmd.joint_targets)
    for tick in range(60, 150):  # partner's last state stays at tick 59
        out = a.step(sensors(1, tick, arm, odom[1]), partner)
    assert not out.state.walking
    assert "partner silent" in out.state.reason
    assert out.arm_cmd.joint_targets == pytest.approx(targets)
    for tick in range(150, 200):
        partner = agents[2].step(sensors(2, tick, arm, odom[2]), None).state
        out = a.step(sensors(1, tick, arm, odom[1]), partner)
    assert out.state.walking and out.state.reason == ""


def test_slip_detected_through_table_leaves_state_1_and_modifies_steps(arm):
    _, agents, odom = make_pair(arm)
    a = agents[1]
    partner = agents[2].step(sensors(2, 0, arm, odom[2]), None).state
    # Robot 2 slipped 3 cm toward robot 1: its hands sit 3 cm back in its torso frame.
    ob = list(partner.object_pose)
    ob[0] -= 0.03
    partner.object_pose = ob
    for tick in range(60):
        partner.header = header(tick * DT, tick, "robot_agent.2", tick)
        out = a.step(sensors(1, tick, arm, odom[1]), partner)
    assert out.state.rp_error[0] == pytest.approx(-0.03, abs=1e-9)
    assert out.state.fsm_state == 3  # < ε2: follower (robot 1) stops
    assert np.isfinite(out.state.mass_share_std)


def _walk_pair(arm, stops: dict[int, int], resumes: dict[int, int], ticks: int, *, mpc=False):
    """Step both agents on each other's state of k − 1; ``stops``/``resumes``: robot → the
    tick before which the command (``mpc``: the news of the MPC gone, back) reaches it."""
    _, agents, odom = make_pair(arm)
    last: dict[int, RobotState | None] = {1: None, 2: None}
    walking = []
    for tick in range(ticks):
        for i in (1, 2):
            if stops.get(i) == tick and mpc:
                agents[i].central_mpc_gone()
            elif stops.get(i) == tick:
                agents[i].stop("stop command: test")
            if resumes.get(i) == tick and mpc:
                agents[i].central_mpc_back()
            elif resumes.get(i) == tick:
                agents[i].resume()
        out = {i: agents[i].step(sensors(i, tick, arm, odom[i]), last[3 - i]) for i in (1, 2)}
        last = {i: out[i].state for i in (1, 2)}
        walking.append((out[1].state.walking, out[2].state.walking))
    return agents, walking


def test_a_stop_reaching_the_agents_ticks_apart_holds_both_in_the_same_phase(arm):
    # Whatever the tick, a stop that reaches robot 2 three ticks after robot 1 must not let
    # one robot stop in double support while the other lifts its next foot.
    for first in range(40, 90, 2):
        agents, walking = _walk_pair(arm, {1: first, 2: first + 3}, {}, first + 60)
        assert all(w1 == w2 for w1, w2 in walking), f"stop at tick {first}"
        assert agents[1].schedule.plan_time == pytest.approx(agents[2].schedule.plan_time)
        assert not walking[-1][0]


def test_the_pair_resumes_on_the_same_tick_once_both_agents_resumed(arm):
    agents, walking = _walk_pair(arm, {1: 50, 2: 50}, {2: 100, 1: 104}, 160)
    assert all(w1 == w2 for w1, w2 in walking)
    assert walking[-1] == (True, True)
    assert agents[1].schedule.plan_time == pytest.approx(agents[2].schedule.plan_time)


@pytest.mark.parametrize("received_at", [0, 7, 30])
def test_a_received_plan_takes_effect_at_its_stamp_plus_the_apply_delay(arm, received_at):
    """However late it arrived within the delay, on the same tick (and at once after it)."""
    sc = load_scenario()
    agent = RobotAgent(1, sc, arm=arm, collides=lambda x, y, yaw: False)
    odom = robot_pose((sc.world.start.x, sc.world.start.y, sc.world.start.yaw), sc.model.L, 1)
    due = max(received_at, round(sc.fsm.plan_apply_delay / DT))
    for tick in range(due + 3):
        if tick == received_at:
            agent.receive_plan(nominal(robot=1), stamp=0.0)
        out = agent.step(sensors(1, tick, arm, odom), None)
        assert bool(out.footsteps.steps) == (tick >= due), tick


def test_the_mpc_gone_stops_both_robots_on_the_same_tick_and_they_walk_on_when_it_is_back(arm):
    # The liveliness news reaches robot 2 two ticks after robot 1, and robot 1 first on return.
    agents, walking = _walk_pair(arm, {1: 61, 2: 63}, {1: 120, 2: 121}, 200, mpc=True)
    assert all(w1 == w2 for w1, w2 in walking)
    assert not any(walking[110]) and walking[-1] == (True, True)
    assert agents[1].schedule.plan_time == pytest.approx(agents[2].schedule.plan_time)


def test_a_partner_without_the_plan_stops_the_pair_until_both_have_the_next_one(arm):
    """Agent 2 restarted fresh (no plan) at tick 60; a new plan reaches both at tick 120."""
    sc, agents, odom = make_pair(arm)
    last: dict[int, RobotState | None] = {1: None, 2: None}
    walking, reasons = [], []
    for tick in range(200):
        if tick == 60:
            agents[2] = RobotAgent(2, sc, arm=arm, collides=lambda x, y, yaw: False)
        if tick == 120:
            for i in (1, 2):
                agents[i].receive_plan(nominal(robot=i), stamp=tick * DT)
        out = {i: agents[i].step(sensors(i, tick, arm, odom[i]), last[3 - i]) for i in (1, 2)}
        last = {i: out[i].state for i in (1, 2)}
        walking.append((out[1].state.walking, out[2].state.walking))
        reasons.append(out[1].state.reason)
    timeout = sc.fsm.partner_timeout_ticks
    assert walking[59] == (True, True) and reasons[59] == ""
    assert reasons[60 + timeout] == "" and reasons[61 + timeout] == "partner has no plan"
    swing = round((1 - sc.gait.double_support_ratio) * sc.gait.step_duration / DT) + 1
    assert not any(w1 for w1, _ in walking[61 + timeout + swing : 120])  # feet down by then
    assert walking[-1] == (True, True)  # the next plan, both on it
    assert all(w1 == w2 for w1, w2 in walking[120:])


def test_a_new_plan_reaching_both_agents_mid_walk_does_not_stop_them(arm):
    _, agents, odom = make_pair(arm)
    last: dict[int, RobotState | None] = {1: None, 2: None}
    for tick in range(150):
        if tick == 70:
            for i in (1, 2):
                agents[i].receive_plan(nominal(robot=i), stamp=tick * DT)
        out = {i: agents[i].step(sensors(i, tick, arm, odom[i]), last[3 - i]) for i in (1, 2)}
        last = {i: out[i].state for i in (1, 2)}
        if tick > 0:  # tick 0 has no partner state yet
            assert out[1].state.reason == out[2].state.reason == "", tick


def test_a_partner_back_from_silence_without_the_plan_never_releases_the_hold(arm):
    """Agent 2 killed at tick 50 (robot 1 holds, partner silent), a fresh one from tick 90."""
    sc, agents, odom = make_pair(arm)
    last: dict[int, RobotState | None] = {1: None, 2: None}
    walking = []
    for tick in range(150):
        if tick == 90:
            agents[2] = RobotAgent(2, sc, arm=arm, collides=lambda x, y, yaw: False)
        partner = last[2] if tick < 50 or tick > 90 else None
        out1 = agents[1].step(sensors(1, tick, arm, odom[1]), partner)
        if tick < 50 or tick >= 90:
            last[2] = agents[2].step(sensors(2, tick, arm, odom[2]), last[1]).state
        last[1] = out1.state
        walking.append(out1.state.walking)
    halted = walking.index(False, 50)
    assert not any(walking[halted:]), f"robot 1 walked again on tick {walking.index(True, halted)}"
    assert out1.state.reason == "partner has no plan"


def test_an_agent_whose_robot_stopped_stepping_without_it_forgets_its_plan(arm):
    """Agent 2 cut off from its robot from tick 50 to 90 (its sensors silent, the robot's
    watchdog ended its steps): back, it forgets the plan its robot did not walk, holds, and
    publishes no steps; robot 1 holds for a partner without a plan, until the next plan."""
    _, agents, odom = make_pair(arm)
    last: dict[int, RobotState | None] = {1: None, 2: None}
    for tick in range(120):
        cut = 50 <= tick < 90
        out1 = agents[1].step(sensors(1, tick, arm, odom[1]), None if cut else last[2])
        if not cut:
            own = msgspec.structs.replace(sensors(2, tick, arm, odom[2]), steps_ended=tick >= 90)
            out2 = agents[2].step(own, last[1])
            last[2] = out2.state
            if tick == 90:
                assert "plan forgotten" in out2.state.reason
        last[1] = out1.state
    assert out2.state.plan_stamp is None and not out2.state.walking
    assert out2.footsteps.steps == []
    assert not out1.state.walking and out1.state.reason == "partner has no plan"


def test_an_agent_whose_robot_walked_on_keeps_its_plan_through_a_sensor_dropout(arm):
    """Sensors silent for 4 ticks while the robot walks the published steps: the plan goes on."""
    _, agents, odom = make_pair(arm)
    last: dict[int, RobotState | None] = {1: None, 2: None}
    for tick in range(120):
        out1 = agents[1].step(sensors(1, tick, arm, odom[1]), last[2])
        if not 50 <= tick < 54:
            last[2] = agents[2].step(sensors(2, tick, arm, odom[2]), last[1]).state
        last[1] = out1.state
    assert last[2].plan_stamp == 0.0 and last[2].walking


def test_a_stop_reason_of_any_length_leaves_states_every_receiver_accepts(arm):
    _, agents, odom = make_pair(arm)
    last: dict[int, RobotState | None] = {1: None, 2: None}
    for tick in range(4):
        if tick == 1:
            agents[1].stop("stop command: " + "s" * 5000)  # a caller that skipped the schema
        out = {i: agents[i].step(sensors(i, tick, arm, odom[i]), last[3 - i]) for i in (1, 2)}
        last = {i: out[i].state for i in (1, 2)}
    for i in (1, 2):
        st = out[i].state
        assert st.stop_requested or st.reason, st
        assert decode(encode(st), RobotState) == st  # within TEXT_MAX, so receivers take it
