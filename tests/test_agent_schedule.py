"""Footstep schedule: sim-time shift, FSM modification, collision fallback, hold/resume."""

import msgspec
import numpy as np
import pytest

from common.config import FsmConfig
from common.messages import Footstep
from services.robot_agent.schedule import FootstepSchedule

DT = 1.0 / 60.0
CFG = FsmConfig()
STEP = 0.6  # s per step
LEN = 0.02  # m between consecutive steps


def nominal(robot=1, n=8):
    # Pair walks along +x (θ = 0): robot 1 faces 0, robot 2 faces π; both move +x.
    yaw = 0.0 if robot == 1 else 3.141592653589793
    return [
        Footstep(
            x=k * LEN,
            y=0.05 if k % 2 else -0.05,
            yaw=yaw,
            side="left" if k % 2 else "right",
            t_start=k * STEP,
            t_end=(k + 1.3) * STEP,
        )
        for k in range(n)
    ]


def run(sched, t_end, state=1, t0=0.0):
    t, k = t0, 0
    while t <= t_end + 1e-9:
        sched.advance(t, state)
        k += 1
        t = t0 + k * DT
    return sched


def test_steps_are_shifted_to_sim_time_from_stamp_plus_delay():
    s = FootstepSchedule(1, CFG, DT)
    s.load(nominal(), stamp=2.0)
    s.advance(2.0, 1)
    steps = s.footsteps()
    assert steps[0].t_start == pytest.approx(2.0 + CFG.start_delay, abs=DT)
    assert steps[3].t_start - steps[2].t_start == pytest.approx(STEP, abs=1e-9)
    assert not s.walking
    run(s, 3.0, t0=2.0)
    assert s.walking and s.locked_count == 1


def test_follower_takes_shorter_steps_in_state_2_and_keeps_the_offset():
    s = FootstepSchedule(1, CFG, DT)  # robot 1 follows when the pair walks +θ
    s.load(nominal(), stamp=0.0)
    run(s, CFG.start_delay + 2.5 * STEP, state=2)
    s.advance(CFG.start_delay + 2.5 * STEP + DT, 1)  # back to state 1: no new change
    xs = [f.x for f in s.footsteps()]
    # Steps 1 and 2 landed in state 2 at half length: 2 × 1 cm short, carried over.
    assert xs[-1] == pytest.approx(7 * LEN - 2 * (1 - CFG.step_scale_slow) * LEN, abs=1e-9)
    assert s.modified


def test_leader_stops_in_state_5():
    s = FootstepSchedule(2, CFG, DT)  # robot 2 leads when the pair walks +θ
    s.load(nominal(robot=2), stamp=0.0)
    run(s, CFG.start_delay + 3.5 * STEP, state=5)
    landed = s._steps[: s.locked_count]
    assert all(st.xy[0] == pytest.approx(0.0, abs=1e-12) for st in landed)


def test_modified_step_that_collides_falls_back_to_the_unmodified_one():
    def wall(x, y, yaw):
        return x > 0.055  # obstacle beyond x = 5.5 cm

    s = FootstepSchedule(2, CFG, DT, collides=wall)
    s.load(nominal(robot=2), stamp=0.0)
    run(s, CFG.start_delay + 1.5 * STEP, state=2)  # leader: 1.5 × longer steps
    landed = [st.xy[0] for st in s._steps[: s.locked_count]]
    assert landed == pytest.approx([0.0, 0.03])  # step 1: 3 cm < wall, modified
    run(s, CFG.start_delay + 2.5 * STEP, state=2, t0=CFG.start_delay + 1.5 * STEP + DT)
    # Step 2 modified would land at 0.03 + 0.03 = 0.06 (in the obstacle): unmodified step,
    # the offset stays at 1 cm.
    assert s._steps[2].xy[0] == pytest.approx(2 * LEN + 0.01)


def test_hold_with_a_foot_in_the_air_stops_at_its_landing_and_resume_continues():
    s = FootstepSchedule(1, CFG, DT)
    s.load(nominal(), stamp=0.0)
    t_hold = CFG.start_delay + 1.5 * STEP  # step 0's foot lifted at 1.3·STEP: it swings
    run(s, t_hold)
    s.hold("partner silent")
    assert s.walking
    run(s, t_hold + 5.0, t0=t_hold + DT)
    assert s.locked_count == 3 and not s.walking  # step 2 landed at 2·STEP, then frozen
    assert s.plan_time == pytest.approx(2 * STEP)
    upcoming = s.footsteps()[-1]
    s.resume()
    run(s, t_hold + 5.0 + 1.0, t0=t_hold + 5.0 + DT)
    assert s.walking
    assert upcoming.t_start > t_hold + 5.0  # the held steps were postponed


def test_hold_in_double_support_stops_at_once_with_no_foot_lifted():
    s = FootstepSchedule(1, CFG, DT)
    s.load(nominal(), stamp=0.0)
    t_hold = CFG.start_delay + 1.2 * STEP  # step 1 landed at 1.0, step 0 lifts at 1.3·STEP
    run(s, t_hold)
    p_hold = s.plan_time
    s.hold("partner silent")
    assert not s.walking
    run(s, t_hold + 5.0, t0=t_hold + DT)
    assert s.locked_count == 2 and s.plan_time == pytest.approx(p_hold)
    t_now = t_hold + 5.0
    supporting = [f for f in s.footsteps() if f.t_start <= t_now < f.t_end]
    assert sorted(f.side for f in supporting) == ["left", "right"]  # both feet still down


def test_hold_before_the_first_swing_keeps_the_start_stance():
    # As the planner makes it: both feet's start stance at t = 0, the left lifts at STEP.
    stance = [
        Footstep(x=0.0, y=0.05, yaw=0.0, side="left", t_start=0.0, t_end=STEP),
        Footstep(x=0.0, y=-0.05, yaw=0.0, side="right", t_start=0.0, t_end=2.3 * STEP),
    ]
    swing = Footstep(x=LEN, y=0.05, yaw=0.0, side="left", t_start=1.7 * STEP, t_end=3.3 * STEP)
    s = FootstepSchedule(1, CFG, DT)
    s.load([*stance, swing], stamp=0.0)
    run(s, CFG.start_delay + 0.5 * STEP)
    s.hold("stop command")
    run(s, CFG.start_delay + 3.0 * STEP, t0=CFG.start_delay + 0.5 * STEP + DT)
    assert s.locked_count == 2 and not s.walking  # the start stance only: no foot lifted


def _run_with_error(sched, t_end, state, rp_err):
    sched.load(nominal(robot=sched.robot), stamp=0.0)
    t, k = 0.0, 0
    while t <= t_end + 1e-9:
        sched.advance(t, state, rp_err)
        k += 1
        t = k * DT
    return sched


def test_a_modification_plans_no_more_separation_than_half_the_error_needs():
    """RP_err −5 mm in state 2: the follower (robot 1) shortens its next step by 2.5 mm (its
    half of the error), not by the paper's full half step (1 cm), and modifies no further
    step while that one is planned but not yet walked on."""
    s = _run_with_error(FootstepSchedule(1, CFG, DT), CFG.start_delay + 1.25 * STEP, 2, -0.005)
    offsets = [f.x - k * LEN for k, f in enumerate(s.footsteps())]
    assert offsets[0] == 0.0
    assert offsets[1:] == pytest.approx([-0.0025] * (len(offsets) - 1), abs=1e-12)


def test_without_an_error_the_fsm_state_alone_does_not_modify_steps():
    s = _run_with_error(FootstepSchedule(2, CFG, DT), CFG.start_delay + 4.5 * STEP, 2, 0.0)
    assert not s.modified


def _run_toward(sched, t_end, offset):
    t, k = 0.0, 0
    while t <= t_end + 1e-9:
        sched.advance(t, 1, 0.0, offset)
        k += 1
        t = k * DT
    return sched


def test_steps_move_toward_the_mpcs_offset_at_most_correction_step_max_each():
    """A 3 cm offset across the axis asked of robot 2: its next steps move 2 cm, then the
    last 1 cm, and every later step keeps the 3 cm; nothing moves along the axis."""
    s = FootstepSchedule(2, CFG, DT)
    s.load(nominal(robot=2), stamp=0.0)
    _run_toward(s, CFG.start_delay + 3.5 * STEP, (0.0, 0.03))
    landed = [st.xy[1] - st.nominal.y for st in s._steps[: s.locked_count]]
    assert landed == pytest.approx([0.0, CFG.correction_step_max, 0.03, 0.03])
    assert all(
        f.y - n.y == pytest.approx(0.03)
        for f, n in zip(s.footsteps()[-3:], nominal(2)[-3:], strict=True)
    )
    assert all(st.xy[0] == pytest.approx(st.nominal.x) for st in s._steps)


@pytest.mark.parametrize("offset", [None, (0.0, 0.0)])
def test_no_step_offset_leaves_the_plan_as_it_is(offset):
    s = FootstepSchedule(1, CFG, DT)
    s.load(nominal(), stamp=0.0)
    _run_toward(s, CFG.start_delay + 4.5 * STEP, offset)
    assert not s.modified


def test_back_in_state_1_the_steps_go_to_the_mpcs_offset_not_where_the_fsm_left_them():
    """Robot 2 lengthens two steps in state 2 (RP_err −4 cm held, so the bound does not cut
    them) by ``fsm.correction_step_max`` each (more than the scale's 1 cm), then in state 1
    its steps go to the MPC's along-axis offset of 1.5 cm, at most ``fsm.correction_step_max``
    per step: the FSM's modifications speed the pair back in sync, the feet end where δ puts
    the real separation."""
    s = FootstepSchedule(2, CFG, DT)  # robot 2 leads: the pair walks +θ, +x here
    s.load(nominal(robot=2), stamp=0.0)
    target = (0.015, 0.0)  # +x moves robot 2 away from robot 1
    t, k = 0.0, 0
    while t <= CFG.start_delay + 2.5 * STEP + 1e-9:
        s.advance(t, 2, -0.04, target)
        k, t = k + 1, (k + 1) * DT
    fsm_offset = s._offset.copy()
    assert fsm_offset == pytest.approx([2 * CFG.correction_step_max, 0.0], abs=1e-9)
    while t <= CFG.start_delay + 6.5 * STEP + 1e-9:
        s.advance(t, 1, 0.0, target)
        k, t = k + 1, (k + 1) * DT
    assert s._offset == pytest.approx(target, abs=1e-12)
    assert all(f.x - n.x == pytest.approx(target[0]) for f, n in zip(
        s.footsteps()[-2:], nominal(2)[-2:], strict=True))  # fmt: skip


def _turning_in_place(robot, n=8):
    """Steps of a turn on the spot: each foot lands where it stood, only its yaw changes."""
    return [
        msgspec.structs.replace(f, x=0.0, yaw=f.yaw + 0.05 * k)
        for k, f in enumerate(nominal(robot=robot, n=n))
    ]


@pytest.mark.parametrize("robot", [1, 2])
def test_a_turns_steps_close_rp_err_though_they_have_no_length_along_the_axis_to_scale(robot):
    """State 4 (1.6 cm too far) on a turn in place: the paper's scales have no step length
    to change, so the first step moves ``fsm.correction_step_max`` toward the partner, cut
    to this robot's half of the error, 0.8 cm."""
    s = FootstepSchedule(robot, CFG, DT)
    s.load(_turning_in_place(robot), stamp=0.0)
    t, k = 0.0, 0
    while t <= CFG.start_delay + 1.5 * STEP + 1e-9:  # step 1 landed, step 2 not yet
        s.advance(t, 4, 0.016)
        k, t = k + 1, (k + 1) * DT
    toward_partner = 1.0 if robot == 1 else -1.0  # robot 1 at −x of robot 2 (θ ≈ 0)
    assert float(np.hypot(*s._offset)) == pytest.approx(0.008, abs=1e-9)
    assert s._offset[0] * toward_partner > 0.0079


def _plan_end(n=8):
    return CFG.start_delay + nominal(n=n)[-1].t_end


class _Clock:
    """Advances one schedule tick by tick, from t = 0, with the FSM state and RP_err given."""

    def __init__(self, sched):
        self.sched, self.k = sched, 0
        sched.load(nominal(robot=sched.robot), stamp=0.0)

    def until(self, t_end, state, rp_err):
        while self.k * DT <= t_end + 1e-9:
            self.sched.advance(self.k * DT, state, rp_err)
            self.k += 1
        return self.sched


def test_a_plan_ending_out_of_sync_ends_in_settling_steps_that_close_half_the_error():
    """RP_err −1.2 cm (too close) in state 2 as the plan ends: robot 2 (the leader along +x)
    stands the MPC's horizon longer, then steps each foot once in place, 6 mm forward (its
    half of the error, within fsm.correction_step_max); no planned step moves."""
    clock = _Clock(FootstepSchedule(2, CFG, DT))
    s = clock.until(_plan_end() - 2 * DT, 1, -0.012)
    n = len(s._steps)
    clock.until(_plan_end() + 0.5, 2, -0.012)
    assert len(s._steps) == n + 2 and not s.done
    settle = s._steps[n:]
    assert [st.nominal.side for st in settle] == [st.nominal.side for st in s._steps[n - 2 : n]]
    assert settle[0].nominal.t_end - _plan_end() + CFG.start_delay > s.settle_lead
    clock.until(_plan_end() + s.settle_lead + 3 * STEP, 2, -0.012)
    assert settle[0].xy[0] - settle[0].nominal.x == pytest.approx(0.006, abs=1e-9)
    assert all(st.xy[0] == pytest.approx(st.nominal.x) for st in s._steps[:n])


def test_a_plan_ending_in_sync_ends_as_planned():
    s = _Clock(FootstepSchedule(2, CFG, DT)).until(_plan_end() + 1.0, 1, 0.0)
    assert len(s._steps) == 8 and s.done


def test_settling_stops_after_settle_rounds_max():
    s = _Clock(FootstepSchedule(2, CFG, DT)).until(_plan_end() + 20.0, 2, -0.012)
    assert len(s._steps) == 8 + 2 * CFG.settle_rounds_max and s.done


def test_a_pair_leaving_sync_after_its_plan_ended_settles_from_where_it_stands():
    """A late slip shows in RP_err only after the last step: the standing pair re-opens its
    final stance and steps in place once the MPC's horizon ahead."""
    clock = _Clock(FootstepSchedule(2, CFG, DT))
    s = clock.until(_plan_end() + 2.0, 1, 0.0)
    assert s.done and len(s._steps) == 8
    clock.until(_plan_end() + 2.5, 2, -0.012)
    assert not s.done and len(s._steps) == 10
    upcoming = s.footsteps()
    assert {f.side for f in upcoming if f.t_start > clock.k * DT} == {"left", "right"}
    first_landing = min(f.t_start for f in upcoming if f.t_start > clock.k * DT)
    assert first_landing > _plan_end() + 2.0 + s.settle_lead  # the swing is a horizon away
    clock.until(_plan_end() + 2.5 + s.settle_lead + 3 * STEP, 2, -0.012)
    assert s._steps[8].xy[0] - s._steps[8].nominal.x == pytest.approx(0.006, abs=1e-9)
