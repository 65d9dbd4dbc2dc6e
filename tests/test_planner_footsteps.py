"""Nominal pace-gait footsteps of both robots along a planned path."""

from __future__ import annotations

import math

import msgspec
import pytest

from common.config import SCENARIO_DIR, Cylinder, WorldConfig, load_scenario
from common.geometry import wrap_angle
from common.pair import robot_pose
from common.world_map import Rect
from services.planner.errors import FootstepCollision
from services.planner.exact import rect_clearance
from services.planner.footsteps import plan_footsteps
from services.planner.search import Planner


def _in_frame(ref, p):
    """(forward, lateral, yaw) of pose p in the frame of pose ref."""
    c, s = math.cos(ref.yaw), math.sin(ref.yaw)
    dx, dy = p.x - ref.x, p.y - ref.y
    return c * dx + s * dy, -s * dx + c * dy, wrap_angle(p.yaw - ref.yaw)


@pytest.fixture(scope="module", params=["default.toml", "corridor.toml"])
def planned(request):
    sc = load_scenario(SCENARIO_DIR / request.param)
    planner = Planner(sc)
    w = sc.world
    res = planner.plan((w.start.x, w.start.y, w.start.yaw), (w.goal.x, w.goal.y, w.goal.yaw))
    steps1, steps2 = plan_footsteps(res.poses, sc, planner.map)
    return sc, res, steps1, steps2


def test_every_footstep_keeps_the_margin_under_an_exact_check(planned):
    sc, _, steps1, steps2 = planned
    g = sc.gait
    for s in steps1 + steps2:
        rect = Rect(s.x, s.y, g.foot_length, g.foot_width, s.yaw)
        assert rect_clearance(rect, sc.world) >= sc.planner.safety_margin - 1e-9, s


def test_pace_gait_moves_both_feet_on_one_side_of_the_axis_together(planned):
    _, _, steps1, steps2 = planned
    assert len(steps1) == len(steps2) > 4
    for a, b in zip(steps1, steps2, strict=True):
        assert (a.side, b.side) in {("left", "right"), ("right", "left")}
        assert (a.t_start, a.t_end) == pytest.approx((b.t_start, b.t_end))


def test_feet_alternate_and_one_foot_always_supports(planned):
    _, _, steps1, _ = planned
    for k in range(2, len(steps1)):
        cur, stance, prev_same = steps1[k], steps1[k - 1], steps1[k - 2]
        assert cur.side != stance.side and cur.side == prev_same.side
        assert cur.t_start > prev_same.t_end  # lands after it lifted: a swing phase
        assert stance.t_start <= prev_same.t_end and stance.t_end >= cur.t_start
        assert cur.t_end > cur.t_start


def test_steps_respect_the_gait_limits_relative_to_the_stance_foot(planned):
    sc, _, steps1, steps2 = planned
    g = sc.gait
    for steps in (steps1, steps2):
        for k in range(2, len(steps)):
            fwd, lat, dyaw = _in_frame(steps[k - 1], steps[k])
            nominal = g.foot_separation if steps[k].side == "left" else -g.foot_separation
            assert abs(fwd) <= g.step_length_max + 1e-9
            assert abs(lat - nominal) <= g.step_lateral_max + 1e-9
            assert abs(dyaw) <= g.step_yaw_max + 1e-9


def test_initial_double_support_and_final_feet_together(planned):
    sc, res, steps1, steps2 = planned
    g, L = sc.gait, sc.model.L
    for robot, steps in ((1, steps1), (2, steps2)):
        for end, sl in ((res.poses[0], steps[:2]), (res.poses[-1], steps[-2:])):
            tx, ty, tyaw = robot_pose(end, L, robot)
            assert {s.side for s in sl} == {"left", "right"}
            for s in sl:
                assert math.hypot(s.x - tx, s.y - ty) == pytest.approx(0.5 * g.foot_separation)
                assert abs(wrap_angle(s.yaw - tyaw)) < 1e-6
        assert steps[0].t_start == steps[1].t_start == 0.0
        assert steps[-1].t_end == pytest.approx(steps[-2].t_end)


def test_robot_one_walks_forward_and_robot_two_backward_on_a_straight_path():
    base = load_scenario()
    sc = msgspec.structs.replace(base, world=WorldConfig(size_x=3.0, size_y=2.0))
    poses = [(0.8 + 0.01 * k, 1.0, 0.0) for k in range(61)]  # 0.6 m along +x
    steps1, steps2 = plan_footsteps(poses, sc)
    for steps, sign in ((steps1, 1.0), (steps2, -1.0)):
        fwd = [_in_frame(steps[0], s)[0] for s in steps]
        assert sign * fwd[-1] > 0.5  # travelled the path in its own forward (+) / backward (-)
        assert all(sign * (b - a) >= -1e-9 for a, b in zip(fwd[::2], fwd[2::2], strict=False))
    # Robot 2 stands ahead of the centre along the axis, robot 1 behind (common.pair).
    assert steps2[0].x > poses[0][0] > steps1[0].x


def test_a_footstep_on_an_obstacle_is_refused():
    base = load_scenario()
    world = WorldConfig(size_x=3.0, size_y=2.0, obstacles=[Cylinder(x=1.5, y=1.05, radius=0.05)])
    sc = msgspec.structs.replace(base, world=world)
    poses = [(0.8 + 0.01 * k, 1.0, 0.0) for k in range(121)]
    with pytest.raises(FootstepCollision, match=r"robot [12] footstep"):
        plan_footsteps(poses, sc)


def test_a_single_pose_path_is_a_double_support_stance():
    sc = load_scenario()
    steps1, steps2 = plan_footsteps([(0.8, 0.7, 0.0)], sc)
    for steps in (steps1, steps2):
        assert sorted(s.side for s in steps) == ["left", "right"]
        assert all(s.t_start == 0.0 and s.t_end > 0.0 for s in steps)
