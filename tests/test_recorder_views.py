"""The run's typed views: Foxglove protobuf and ROS 2 CDR channels, read back with their own
decoders (``mcap-protobuf-support``, ``mcap-ros2-support``) and checked against the truth
and against the JSON messages they come from; run time as ``log_time``; the log channel.

One second of the default scenario from the in-process composition (real MuJoCo, agents,
MPC) is written by :class:`~services.recorder.mcap_run.RunWriter` as the recorder writes it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import msgspec
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoders
from mcap_ros2.decoder import DecoderFactory as Ros2Decoders

from common import config as cfg
from common import messages as m
from common.keys import Keys
from common.loop import Composition, TickRecord
from services.recorder import frames
from services.recorder.foxglove import FoxgloveChannels
from services.recorder.mcap_run import RunWriter
from services.recorder.reading import read_run
from services.recorder.ros2 import Ros2Channels
from tests.samples import sample

TICKS = 60
KEYS = Keys("tandem")
T_NS = round(1e9 / 60)


@dataclass
class Written:
    scenario: cfg.Scenario
    records: list[TickRecord]
    sensors: list[m.Sensors]
    logs: list[m.LogLine]
    path: Path


def _header(sender: str, tick: int, seq: int) -> m.Header:
    return m.Header(stamp=tick / 60, tick=tick, sender=sender, seq=seq)


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> Written:
    scenario = cfg.load_scenario()
    comp = Composition(scenario)
    goal = scenario.world.goal
    assert goal is not None
    comp.send_goal((goal.x, goal.y, goal.yaw))
    records = comp.run(TICKS)
    run = tmp_path_factory.mktemp("views") / "run"
    writer = RunWriter(
        run, KEYS, extras=(FoxgloveChannels(KEYS, scenario), Ros2Channels(KEYS, scenario))
    )
    base = sample(m.Sensors)
    sensors, logs = [], []
    for k, r in enumerate(records):
        tick = r.truth.header.tick
        clock = m.Clock(header=_header("simulator", tick, k), mode="lockstep")
        writer.write(KEYS.clock, m.encode(clock), 1_000 + k)
        writer.write(KEYS.truth, m.encode(r.truth), 1_000 + k)
        for i in (1, 2):
            s = msgspec.structs.replace(
                base,
                header=_header("simulator", tick, 2 * k + i),
                robot=i,
                imu_acc=[0.1 * i, 0.01 * k, 9.81],
                imu_gyro=[0.0, 0.001 * k, 0.02 * i],
                odometry=[r.truth.robots[i - 1].com[0], r.truth.robots[i - 1].com[1], 0.1 * i],
            )
            sensors.append(s)
            writer.write(KEYS.sensors(i), m.encode(s), 1_000 + k)
        for i, state in r.states.items():
            writer.write(KEYS.state(i), m.encode(state), 1_000 + k)
        if k % 20 == 0:
            line = m.LogLine(
                header=_header("planner", tick, k),
                level="warning" if k else "info",
                line=f"t=00:00:00.000 level=info service=planner msg=tick{k}",
            )
            logs.append(line)
            writer.write(KEYS.log("planner"), m.encode(line), 1_000 + k)
    writer.close()
    return Written(scenario, records, sensors, logs, writer.path)


def _decoded(path: Path, topic_prefix: str = "") -> dict[str, list]:
    """Every message of the channels whose topic starts with ``topic_prefix``, decoded by
    the decoders of its own schema encoding: topic → [(log_time, decoded)]."""
    out: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[ProtobufDecoders(), Ros2Decoders()])
        summary = reader.get_summary()
        assert summary is not None
        topics = [
            c.topic
            for c in summary.channels.values()
            if c.topic.startswith(topic_prefix) and c.message_encoding != "json"
        ]
        for _schema, channel, message, decoded in reader.iter_decoded_messages(
            topics=topics, log_time_order=False
        ):
            out.setdefault(channel.topic, []).append((message.log_time, decoded))
    return out


def _yaw(q) -> float:
    return 2 * math.atan2(q.z, q.w)


def _compose(parent, child) -> tuple[float, float, float, float]:
    """``parent ∘ child`` of two planar transforms (translation, rotation about z)."""
    yaw = _yaw(parent.rotation)
    c, s = math.cos(yaw), math.sin(yaw)
    t, u = parent.translation, child.translation
    return t.x + c * u.x - s * u.y, t.y + s * u.x + c * u.y, t.z + u.z, yaw + _yaw(child.rotation)


def test_foxglove_tf_composes_map_odom_base_link_to_the_true_torso_and_table(
    written: Written,
) -> None:
    tfs = _decoded(written.path, "/foxglove/tf")["/foxglove/tf"]
    assert len(tfs) == TICKS
    for k, ((log_time, tf), r) in enumerate(zip(tfs, written.records, strict=True)):
        assert log_time == round(r.truth.header.stamp * 1e9)
        by_child = {t.child_frame_id: t for t in tf.transforms}
        for i, robot in enumerate(r.truth.robots, start=1):
            to_odom, to_base = by_child[frames.odom(i)], by_child[frames.base_link(i)]
            assert (to_odom.parent_frame_id, to_base.parent_frame_id) == ("map", frames.odom(i))
            x, y, z, yaw = _compose(to_odom, to_base)
            assert (x, y, z) == pytest.approx(robot.com, abs=1e-9)
            assert math.remainder(yaw - robot.yaw, 2 * math.pi) == pytest.approx(0, abs=1e-9)
            # odom → base_link is the robot's newest estimate (the state of the tick before:
            # a tick's states come after its truth), the truth before there is one
            estimate = written.records[k - 1].states[i].com if k else robot.com
            assert (to_base.translation.x, to_base.translation.y) == pytest.approx(estimate[:2])
        table = by_child["table"]
        assert (table.translation.x, table.translation.y) == pytest.approx(r.truth.table[:2])
        assert _yaw(table.rotation) == pytest.approx(r.truth.table[2], abs=1e-9)


def test_foxglove_scene_draws_torsos_feet_zmp_support_and_table_and_the_map(
    written: Written,
) -> None:
    views = _decoded(written.path, "/foxglove/")
    scenes = views["/foxglove/scene"]
    assert len(scenes) == TICKS
    for (_, scene), r in zip(scenes, written.records, strict=True):
        entities = {e.id: e for e in scene.entities}
        assert entities["table"].frame_id == "table" and entities["table"].frame_locked
        for i, robot in enumerate(r.truth.robots, start=1):
            torso = entities[f"robot_{i}/torso"]
            assert torso.frame_id == frames.base_link(i) and len(torso.cubes) == 1
            feet = entities[f"robot_{i}/feet"]
            assert [v for c in feet.cubes for v in (c.pose.position.x, c.pose.position.y)] == (
                pytest.approx([v for f in robot.feet for v in f[:2]])
            )
            zmp = entities[f"robot_{i}/zmp"]
            p = zmp.spheres[0].pose.position
            assert (p.x, p.y) == pytest.approx(robot.zmp)
            assert (zmp.spheres[0].color.g > 0.5) == robot.zmp_in_support
            ring = [v for q in zmp.lines[0].points for v in (q.x, q.y)]
            assert ring == pytest.approx([v for q in robot.support_polygon for v in q])
    ((_, map_scene),) = views["/foxglove/map"]
    (entity,) = map_scene.entities
    world = written.scenario.world
    boxes = [o for o in world.obstacles if isinstance(o, cfg.Box)]
    cylinders = [o for o in world.obstacles if isinstance(o, cfg.Cylinder)]
    assert len(entity.cubes) == 1 + len(boxes)  # the floor and each box
    assert len(entity.cylinders) == len(cylinders)
    poses = views["/foxglove/robot_2/pose"]
    assert [v for _, p in poses for v in (p.pose.position.x, p.pose.position.y)] == (
        pytest.approx([v for r in written.records for v in r.truth.robots[1].com[:2]])
    )
    assert all(p.frame_id == "map" for _, p in poses)


def test_ros2_channels_decode_message_by_message_as_the_json_ones(written: Written) -> None:
    views = _decoded(written.path, "/")
    clocks = views["/clock"]
    assert [c.clock.sec * 10**9 + c.clock.nanosec for _, c in clocks] == [
        round(r.truth.header.stamp * 1e9) for r in written.records
    ]
    for i in (1, 2):
        mine = [s for s in written.sensors if s.robot == i]
        imu = views[f"/tandem/robot_{i}/sensors/imu"]
        assert len(imu) == len(mine)
        for (_, got), s in zip(imu, mine, strict=True):
            assert got.header.frame_id == frames.base_link(i)
            acc, gyro = got.linear_acceleration, got.angular_velocity
            assert [acc.x, acc.y, acc.z] == pytest.approx(s.imu_acc)
            assert [gyro.x, gyro.y, gyro.z] == pytest.approx(s.imu_gyro)
            assert got.orientation_covariance[0] == -1.0
        joints = views[f"/tandem/robot_{i}/sensors/joint_states"]
        for (_, got), s in zip(joints, mine, strict=True):
            assert dict(zip(got.name, got.position, strict=True)) == pytest.approx(
                s.joint_positions
            )
        poses = views[f"/tandem/robot_{i}/state/pose"]
        states = [r.states[i] for r in written.records]
        for (_, got), state in zip(poses, states, strict=True):
            assert got.header.frame_id == frames.odom(i)
            assert (got.pose.position.x, got.pose.position.y) == pytest.approx(state.com[:2])
            assert _yaw(got.pose.orientation) == pytest.approx(state.com[2], abs=1e-9)
        zmps = views[f"/tandem/sim/truth/robot_{i}/zmp"]
        assert [v for _, z in zmps for v in (z.point.x, z.point.y)] == pytest.approx(
            [v for r in written.records for v in r.truth.robots[i - 1].zmp]
        )
    tfs = views["/tf"]
    for (_, tf), r in zip(tfs, written.records, strict=True):
        by_child = {t.child_frame_id: t.transform for t in tf.transforms}
        x, y, z, _ = _compose(by_child[frames.odom(1)], by_child[frames.base_link(1)])
        assert (x, y, z) == pytest.approx(r.truth.robots[0].com, abs=1e-9)
    markers = views["/tandem/sim/truth/markers"]
    assert 9 <= len(markers) <= 11  # 10 Hz over one second
    assert {mk.ns for mk in markers[0][1].markers} >= {"robot_1/torso", "robot_2/feet", "table"}
    assert views["/tandem/map"][0][1].markers


def test_every_ros2_topic_is_a_legal_ros2_name(written: Written) -> None:
    from services.recorder.ros2_names import legal

    with open(written.path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    ros = [c.topic for c in summary.channels.values() if c.message_encoding == "cdr"]
    assert ros and all(legal(t) for t in ros), [t for t in ros if not legal(t)]


def test_log_lines_become_foxglove_log_and_rosout(written: Written) -> None:
    views = _decoded(written.path, "/")
    fox = [x for _, x in views["/foxglove/log"]]
    ros = [x for _, x in views["/rosout"]]
    assert [x.message for x in fox] == [x.line for x in written.logs]
    assert [x.msg for x in ros] == [x.line for x in written.logs]
    assert [x.level for x in fox] == [2, 3, 3]  # INFO, WARNING
    assert [x.level for x in ros] == [20, 30, 30]
    assert {x.name for x in fox} == {"planner"} and {x.name for x in ros} == {"planner"}


def test_log_time_is_run_time_and_publish_time_the_wall_clock(written: Written) -> None:
    messages, contents = read_run(written.path)
    truths = [x for x in messages if x.key == KEYS.truth]
    assert [x.log_time_ns for x in truths] == [
        round(r.truth.header.stamp * 1e9) for r in written.records
    ]
    assert [x.publish_time_ns for x in truths] == [1_000 + k for k in range(TICKS)]
    loss = contents.metadata["loss"]
    assert loss["resets"] == "0"
    assert "extra_errors:foxglove" not in loss and int(loss["extra_messages:foxglove"]) > TICKS


class _Broken:
    """Fails to derive (``derive``), or derives but has no schema (``schemaless``)."""

    def __init__(self, schemaless: bool = False) -> None:
        self.schemaless = schemaless

    name = "broken"
    schema_encoding = "protobuf"
    message_encoding = "protobuf"
    kinds = frozenset({m.Truth})

    def schema(self, name: str) -> bytes:
        raise KeyError(name)

    def on_file(self) -> None:
        pass

    def derive(self, key: str, msg: m.Message, log_time_ns: int) -> list:
        if self.schemaless:
            from services.recorder.extra import Derived

            return [Derived("/broken", "no.Such", b"x")]
        raise ValueError("a value the schema cannot hold")


def test_an_extra_channel_that_fails_is_counted_and_the_record_is_whole(
    written: Written, tmp_path: Path
) -> None:
    for schemaless in (False, True):
        writer = RunWriter(tmp_path / f"run{schemaless}", KEYS, extras=(_Broken(schemaless),))
        for r in written.records:
            writer.write(KEYS.truth, m.encode(r.truth), 0)
        writer.close()
        messages, contents = read_run(writer.path)
        assert len([x for x in messages if x.key == KEYS.truth]) == TICKS
        assert contents.metadata["loss"]["extra_errors:broken"] == str(TICKS)


def test_run_time_goes_on_across_a_simulator_reset() -> None:
    from services.recorder.timeline import RunClock

    clock = RunClock()
    stamps = [clock.on_clock(k * T_NS) for k in range(10)]
    assert clock.at(5 * T_NS) == 5 * T_NS
    after = [clock.on_clock(k * T_NS) for k in range(3)]  # the reset: tick 0 again
    assert stamps + after == sorted(stamps + after) and after[0] == stamps[-1] + T_NS
    assert clock.resets == 1
    assert clock.at(T_NS) == after[1]  # a message of the new epoch
    assert clock.at(9 * T_NS + 2_000_000_000) == 9 * T_NS + 2_000_000_000  # a late old one
    assert clock.at(None) == after[-1]  # no header: the newest clock's time


def test_every_json_schema_field_has_a_description() -> None:
    from tests.samples import all_message_types

    for kind in all_message_types():
        schema = m.json_schema(kind)
        for name, definition in schema["$defs"].items():
            for field, prop in definition.get("properties", {}).items():
                assert prop.get("description"), f"{name}.{field} has no description"
    truth = m.json_schema(m.RobotTruth)["$defs"]["RobotTruth"]["properties"]
    assert "m/s" in truth["com_vel"]["description"] and "world" in truth["com_vel"]["description"]
    assert "rad" in truth["yaw"]["description"] and "1e9" in truth["yaw"]["description"]


def test_a_schema_with_descriptions_still_validates_its_messages() -> None:
    import jsonschema

    from tests.samples import all_message_types

    for kind in all_message_types():
        jsonschema.validate(json.loads(m.encode(sample(kind))), m.json_schema(kind))


def test_a_services_log_lines_go_out_bounded_and_never_nested(monkeypatch) -> None:
    from common import runtime
    from common.logs import Logger
    from common.runtime import LOG_BURST, LogChannel

    monkeypatch.setattr(runtime, "LOG_RATE", 0.0)  # no refill while the loop runs, however slow

    sent: list[m.LogLine] = []

    class Publisher:
        def header(self, stamp: float, tick: int) -> m.Header:
            return m.Header(stamp=stamp, tick=tick, sender="planner", seq=len(sent))

        def put(self, msg: m.LogLine) -> None:
            sent.append(msg)
            log.info("nested: must not be published")  # the bus layer logging, say

    svc = SimpleNamespace(
        bus=SimpleNamespace(publisher=lambda key, kind: Publisher()),
        keys=KEYS,
        name="planner",
        counters={"log_dropped": 0},
        _clock_stamp=1.5,
        tick=90,
    )
    import io

    log = Logger("planner", io.StringIO())
    log.sink = LogChannel(svc)  # type: ignore[arg-type]
    log.debug("not published")
    for k in range(LOG_BURST + 50):
        log.info("line", k=k)
    assert len(sent) == LOG_BURST
    assert svc.counters["log_dropped"] >= 50
    assert sent[0].header.stamp == 1.5 and sent[0].level == "info"
    assert "msg=line k=0" in sent[0].line
    assert not any("nested" in x.line for x in sent)
