"""The Rerun scene of a run: what each message becomes, read back from the saved ``.rrd``.

Two seconds of the default scenario from the in-process composition (real MuJoCo, agents,
MPC) go through :class:`services.recorder.rerun_mapping.RerunMapper` into a file, which Rerun's own
chunk reader reads back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import msgspec
import numpy as np
import pytest

from common import config as cfg
from common import messages as m
from common.keys import Keys
from common.loop import Composition, TickRecord
from common.robot_model import NOMINAL_HAND
from services.recorder.rerun_mapping import RerunMapper
from services.recorder.rerun_sink import RerunTarget, open_stream
from services.recorder.robot_geoms import robot_geoms
from tests.rrd import Entity, View, read_blueprint, read_rrd

TICKS = 120
OUTSIDE_TICK = 50
"""The tick whose robot 1 ZMP the test marks as outside its support polygon."""
KEYS = Keys()
GREEN, RED = 0x00C800FF, 0xE60000FF
"""The ZMP marker's colours packed as Rerun stores them (RGBA)."""


@dataclass
class Logged:
    scenario: cfg.Scenario
    records: list[TickRecord]
    path: m.Path
    error: m.Error
    scene: dict[str, Entity]
    rrd: Path


@pytest.fixture(scope="module")
def logged(tmp_path_factory: pytest.TempPathFactory) -> Logged:
    scenario = cfg.load_scenario()
    comp = Composition(scenario)
    start, goal = scenario.world.start, scenario.world.goal
    assert goal is not None
    comp.send_goal((goal.x, goal.y, goal.yaw))
    records = comp.run(TICKS)
    bad = records[OUTSIDE_TICK].truth
    robots = [msgspec.structs.replace(bad.robots[0], zmp_in_support=False), bad.robots[1]]
    records[OUTSIDE_TICK].truth = msgspec.structs.replace(bad, robots=robots)

    plan = comp.planner.plan((start.x, start.y, start.yaw), (goal.x, goal.y, goal.yaw))
    path = m.Path(
        header=m.Header(stamp=0.0, tick=0, sender="planner", seq=0),
        poses=[list(p) for p in plan.poses],
        cost_s=plan.cost_s,
        expansions=plan.expansions,
        goal=m.Goal(x=goal.x, y=goal.y, yaw=goal.yaw),
    )
    error = m.Error(
        header=m.Header(stamp=1.0, tick=60, sender="central_mpc", seq=0),
        service="central_mpc",
        key=KEYS.state(1),
        reason="field `com`: expected an array of length 3",
    )

    rrd = tmp_path_factory.mktemp("rerun") / "run.rrd"
    rec = open_stream(RerunTarget("save", str(rrd)), recording_id="test")
    assert rec is not None
    mapper = RerunMapper(rec, KEYS)
    mapper.log_scenario(scenario)
    mapper.log(KEYS.planner_path, path)
    for r in records:
        mapper.log(KEYS.truth, r.truth)
        for i, state in r.states.items():
            mapper.log(KEYS.state(i), state)
        if r.plan is not None:
            mapper.log(KEYS.mpc_plan, r.plan)
    mapper.log(KEYS.error("central_mpc"), error)
    rec.flush()
    rec.disconnect()
    return Logged(scenario, records, path, error, read_rrd(Path(rrd)), Path(rrd))


def close(drawn: list, expected: list) -> None:
    """Rerun stores positions as float32."""
    np.testing.assert_allclose(np.array(drawn), np.array(expected), rtol=0, atol=1e-5)


def _scalars(entity: Entity) -> list[float]:
    return [v[0] for v in entity.columns["Scalars:scalars"]]


def test_the_map_is_static_with_every_obstacle(logged: Logged) -> None:
    world = logged.scenario.world
    boxes = [o for o in world.obstacles if isinstance(o, cfg.Box)]
    cylinders = [o for o in world.obstacles if isinstance(o, cfg.Cylinder)]
    scene = logged.scene
    assert scene["/world/floor"].static
    drawn = scene["/world/obstacles/boxes"]
    assert drawn.static
    close(drawn.columns["Boxes3D:centers"][0], [[b.x, b.y, b.height / 2] for b in boxes])
    if cylinders:
        assert len(scene["/world/obstacles/cylinders"].columns["Cylinders3D:centers"][0]) == len(
            cylinders
        )


def test_every_truth_draws_the_table_and_moves_both_robots_at_its_sim_time(
    logged: Logged,
) -> None:
    truths = [r.truth for r in logged.records]
    stamps = [t.header.stamp for t in truths]
    table = logged.scene["/world/table"]
    assert table.sim_time_s == pytest.approx(stamps, abs=1e-9)
    close([c[0] for c in table.columns["Boxes3D:centers"]], [[*t.table[:2], 0.25] for t in truths])
    assert [a[0]["angle"] for a in table.columns["Boxes3D:rotation_axis_angles"]] == pytest.approx(
        [t.table[2] for t in truths], abs=1e-5
    )
    for i in (1, 2):
        body = logged.scene[f"/world/robot{i}/base_link"]
        assert body.sim_time_s == pytest.approx(stamps, abs=1e-9)
        close(
            [c[0] for c in body.columns["Transform3D:translation"]],
            [t.robots[i - 1].com for t in truths],
        )
        angles = [a[0]["angle"] for a in body.columns["Transform3D:rotation_axis_angle"]]
        assert angles == pytest.approx([t.robots[i - 1].yaw for t in truths], abs=1e-5)
        feet = logged.scene[f"/world/robot{i}/feet"].columns["Boxes3D:centers"]
        assert [len(f) for f in feet] == [len(t.robots[i - 1].feet) for t in truths]


def test_each_robot_is_drawn_once_from_the_mjcfs_geoms_under_its_base_link(
    logged: Logged,
) -> None:
    geoms = {g.name: g for g in robot_geoms()}
    assert {"torso", "head", "pelvis", "l_forearm", "r_wrist"} <= set(geoms)
    for i in (1, 2):
        parts = {
            path.rsplit("/", 1)[1]: entity
            for path, entity in logged.scene.items()
            if path.startswith(f"/world/robot{i}/base_link/")
        }
        assert set(parts) == set(geoms)
        assert all(e.static and len(e) == 1 for e in parts.values())
        torso = parts["torso"]
        close(torso.columns["Transform3D:translation"][0], [geoms["torso"].pos])
        close(torso.columns["Boxes3D:half_sizes"][0], [geoms["torso"].size])
        forearm = parts["l_forearm"].columns
        assert forearm["Capsules3D:lengths"][0] == pytest.approx([2 * geoms["l_forearm"].size[1]])
    # at the carrying posture, each wrist capsule ends at the grip point the agents hold
    for side in ("l", "r"):
        wrist = geoms[f"{side}_wrist"]
        half = wrist.size[1]
        ends = [np.array(wrist.pos) + _rotate(wrist.quat, (0.0, 0.0, h)) for h in (half, -half)]
        hand = np.array(NOMINAL_HAND[f"{side}_hand"])
        assert min(np.linalg.norm(e - hand) for e in ends) < 1e-3, (side, ends, hand)


def _rotate(quat: tuple[float, float, float, float], v: tuple[float, float, float]) -> np.ndarray:
    """``v`` rotated by the unit quaternion ``quat`` (x, y, z, w)."""
    q, w = np.array(quat[:3]), quat[3]
    u = np.array(v)
    return u + 2 * w * np.cross(q, u) + 2 * np.cross(q, np.cross(q, u))


def test_the_blueprint_gives_each_scale_its_own_plot(logged: Logged) -> None:
    views = {v.name: v for v in read_blueprint(logged.rrd)}
    assert views["scene"].kind == "3D" and views["scene"].origin == "world"
    plots = [v for v in views.values() if v.kind == "TimeSeries"]
    series = [
        p
        for p, e in logged.scene.items()
        if p.startswith("/plots/") and "Scalars:scalars" in e.columns
    ]

    def shown_by(view: View) -> set[str]:
        return {p for p in series if p.startswith(f"/{view.origin}/")}

    assert set().union(*(shown_by(v) for v in plots)) == set(series)  # every series is plotted
    assert shown_by(views["CoM distance (m)"]) == {"/plots/com_distance/true"}
    errors = {p for p in series if "/errors/" in p}
    assert {
        "/plots/errors/pair/rp_err_robot1",
        "/plots/errors/pair/delta_xc",
        "/plots/errors/zmp/robot2",
        "/plots/errors/com_tracking/robot1",
    } <= errors
    for view in plots:  # an error never shares an axis with a position or a distance
        shown = shown_by(view)
        assert shown <= errors or not shown & errors, view


def test_the_zmp_marker_is_green_inside_the_support_and_red_outside(logged: Logged) -> None:
    colors = [c[0] for c in logged.scene["/world/robot1/zmp"].columns["Points3D:colors"]]
    expected = [GREEN] * TICKS
    expected[OUTSIDE_TICK] = RED
    assert colors == expected
    measured = _scalars(logged.scene["/plots/zmp/robot1/measured_x"])
    assert measured == pytest.approx([r.truth.robots[0].zmp[0] for r in logged.records])


def test_the_plots_follow_the_agents_states_and_the_mpc_plan(logged: Logged) -> None:
    records, scene = logged.records, logged.scene
    for i in (1, 2):
        states = [r.states[i] for r in records]
        assert _scalars(scene[f"/plots/fsm/robot{i}"]) == [s.fsm_state for s in states]
        assert _scalars(scene[f"/plots/mass/share_robot{i}"]) == pytest.approx(
            [s.mass_share for s in states]
        )
        plans = [r.plan for r in records if r.plan is not None]
        # the agents take the plan at its stamp + plan_apply_delay, the MPC (one tick
        # behind) solves from the tick after; it stands before, with no plan to draw
        first = round(logged.scenario.fsm.plan_apply_delay / logged.scenario.model.T) + 1
        assert [p.header.tick for p in plans] == list(range(first, TICKS))
        assert _scalars(scene[f"/plots/zmp/robot{i}/reference"]) == pytest.approx(
            [p.zmp_ref[i - 1][0] for p in plans]
        )
    assert _scalars(scene["/plots/mass/estimated"]) == pytest.approx(
        [r.states[1].mass_share + r.states[2].mass_share for r in records]
    )
    assert _scalars(scene["/plots/mpc/solve_time"]) == pytest.approx(
        [r.plan.solve_time_s for r in records if r.plan is not None]
    )
    true_distance = [
        math.dist(r.truth.robots[0].com[:2], r.truth.robots[1].com[:2]) for r in records
    ]
    assert _scalars(scene["/plots/com_distance/true"]) == pytest.approx(true_distance)


def test_the_path_and_the_goal_are_drawn_and_errors_are_logged_as_text(logged: Logged) -> None:
    scene = logged.scene
    strip = scene["/world/path"].columns["LineStrips3D:strips"][0][0]
    assert len(strip) == len(logged.path.poses)
    assert strip[-1][:2] == pytest.approx(logged.path.poses[-1][:2], abs=1e-5)
    goal = logged.scenario.world.goal
    assert goal is not None
    assert scene["/world/goal"].columns["Points3D:positions"][-1][0][:2] == pytest.approx(
        [goal.x, goal.y], abs=1e-5
    )
    ((text,),) = scene["/log/errors"].columns["TextLog:text"]
    assert logged.error.key in text and logged.error.reason in text
    assert scene["/log/errors"].sim_time_s == [1.0]
