"""The replay's parts without a bus: the fast MCAP pass, the player's window, pause and clock,
the column scene against the mapper's, and the ROS 2 names (``services/recorder``)."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from common import config as cfg
from common import messages as m
from common.keys import Keys
from common.loop import Composition
from services.recorder.bus_player import Player
from services.recorder.mcap_run import RunWriter
from services.recorder.reading import RecordedMessage, iter_run, read_run
from services.recorder.rerun_batch import ColumnLogger, sim_time_ns
from services.recorder.rerun_mapping import RerunMapper
from services.recorder.rerun_sink import RerunTarget, open_stream
from services.recorder.ros2_names import legal, rmw_zenoh_key, topic
from tests.malformed import every_key
from tests.rrd import read_blueprint, read_rrd

KEYS = Keys("tandem")


# -- ROS 2 names -----------------------------------------------------------------------------


def test_every_tandem_key_maps_to_a_distinct_legal_ros2_name() -> None:
    for root in ("tandem", "t1a2b3c4", "e2e-run.7"):
        keys = every_key(Keys(root))
        names = [topic(k) for k in keys]
        assert len(keys) > 50
        assert all(legal(n) for n in names), [n for n in names if not legal(n)]
        assert len(set(names)) == len(names)


def test_ros2_names_read_like_the_keys() -> None:
    assert topic("tandem/robot/1/state") == "/tandem/robot_1/state"
    assert topic("tandem/robot_agent.2/log") == "/tandem/robot_agent_2/log"
    assert topic("tandem/cmd/sim/reset") == "/tandem/cmd/sim/reset"
    assert topic("7up/x") == "/n7up/x"
    assert not legal("/tandem/robot/1/state") and not legal("tandem/x") and not legal("/a__b")
    assert not legal("/a_/b") and legal("/tf") and legal("/tandem/robot_1/sensors/imu")


def test_the_rmw_zenoh_key_of_a_topic() -> None:
    key = rmw_zenoh_key("/tandem/robot_1/sensors/imu", "sensor_msgs/msg/Imu", "RIHS01_ab", 3)
    assert key == "3/tandem/robot_1/sensors/imu/sensor_msgs::msg::dds_::Imu_/RIHS01_ab"


# -- the fast MCAP pass ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from tests.samples import sample

    writer = RunWriter(
        tmp_path_factory.mktemp("scan") / "run",
        KEYS,
        metadata={"a": "b"},
        attachments={"x.txt": ("text/plain", b"hello")},
        chunk_size=4096,
    )
    for k in range(300):
        clock = m.Clock(header=m.header(k / 60, k, "simulator", k), mode="lockstep")
        writer.write(KEYS.clock, m.encode(clock), 10_000 + k)
        writer.write(KEYS.state(1 + k % 2), m.encode(sample(m.RobotState, seed=k)), 10_000 + k)
    writer.write(KEYS.goal, b'{"x": 1, "y": 2}', 99)
    writer.close()
    return writer.path


def test_the_fast_pass_reads_what_the_mcap_library_reads(small_run: Path) -> None:
    messages, contents = read_run(small_run)
    with open(small_run, "rb") as f:
        reader = make_reader(f)
        expected = [
            (c.topic, msg.data, msg.log_time, msg.publish_time, s.name if s else "")
            for s, c, msg in reader.iter_messages(log_time_order=False)
        ]
    assert [(x.key, x.payload, x.log_time_ns, x.publish_time_ns, x.schema) for x in messages] == (
        expected
    )
    assert contents.attachments == {"x.txt": b"hello"}
    assert contents.metadata["tandem"] == {"a": "b"} and contents.metadata["loss"]["messages"]
    assert not contents.truncated
    assert contents.encodings[KEYS.clock] == "json"


def test_the_fast_pass_stops_quietly_at_a_cut_and_says_so(small_run: Path, tmp_path: Path) -> None:
    whole, _ = read_run(small_run)
    data = small_run.read_bytes()
    for cut in (len(data) // 3, len(data) // 2, len(data) - 100):
        part = tmp_path / f"cut{cut}.mcap"
        part.write_bytes(data[:cut])
        messages, contents = read_run(part)
        assert contents.truncated
        assert [x.payload for x in messages] == [x.payload for x in whole[: len(messages)]]


# -- the player ------------------------------------------------------------------------------


def _msgs(n: int, step_ns: int = 10_000_000) -> list[RecordedMessage]:
    out = []
    for k in range(n):
        out.append(RecordedMessage(KEYS.clock, b"c%d" % k, k * step_ns, 0, "tandem.Clock"))
        out.append(RecordedMessage(KEYS.state(1), b"s%d" % k, k * step_ns, 0, ""))
    return out


def test_the_player_puts_the_window_and_the_clock_whatever_the_filter() -> None:
    sent: list[tuple[str, bytes]] = []
    player = Player(
        lambda k, p: sent.append((k, p)),
        rate=0,
        start_s=0.2,
        end_s=0.5,
        topics="/robot/",
        clock_key=KEYS.clock,
    )
    player.play(iter(_msgs(100)))
    assert [p for k, p in sent if k == KEYS.clock] == [b"c%d" % k for k in range(20, 51)]
    assert [p for k, p in sent if k != KEYS.clock] == [b"s%d" % k for k in range(20, 51)]


def test_the_player_keeps_the_pace_and_stands_while_paused() -> None:
    times: list[float] = []
    player = Player(lambda k, p: times.append(time.monotonic()), rate=2.0, topics="/robot/")
    began = time.monotonic()
    threading.Timer(0.2, player.pause).start()
    threading.Timer(0.7, player.resume).start()
    player.play(iter(_msgs(60)))  # 0.6 s of run time: 0.3 s at rate 2, plus the pause
    took = time.monotonic() - began
    assert 0.75 <= took <= 1.5, took
    assert player.paused_s == pytest.approx(0.5, abs=0.15)
    gaps = np.diff(times)
    assert gaps.max() == pytest.approx(0.5, abs=0.15)  # nothing went out during the pause
    assert len(times) == 60


# -- the column scene ------------------------------------------------------------------------


def test_the_column_scene_is_the_mappers_scene(tmp_path: Path) -> None:
    scenario = cfg.load_scenario()
    comp = Composition(scenario)
    goal = scenario.world.goal
    assert goal is not None
    comp.send_goal((goal.x, goal.y, goal.yaw))
    records = comp.run(40)

    def rrd_of(batch: bool) -> Path:
        return tmp_path / f"{batch}.rrd"

    def scene(batch: bool) -> dict:
        rrd = rrd_of(batch)
        rec = open_stream(RerunTarget("save", str(rrd)), recording_id="t")
        assert rec is not None
        mapper = RerunMapper(rec, KEYS)
        sink = ColumnLogger(rec, mapper) if batch else mapper
        for r in records:
            for key, msg in [
                (KEYS.truth, r.truth),
                *((KEYS.state(i), s) for i, s in r.states.items()),
            ]:
                sink.log(key, msg) if not batch else sink.add(key, msg)
            if r.plan is not None:
                sink.log(KEYS.mpc_plan, r.plan) if not batch else sink.add(KEYS.mpc_plan, r.plan)
        if batch:
            sink.flush()
        rec.flush()
        rec.disconnect()
        return read_rrd(rrd)

    one, columns = scene(False), scene(True)
    assert set(columns) == set(one)
    for path, entity in one.items():
        other = columns[path]
        assert other.sim_time_s == entity.sim_time_s, path  # to the nanosecond
        for name, values in entity.columns.items():
            if name.endswith(
                ("centers", "positions", "scalars", "strips", "colors", "translation", "half_sizes")
            ):
                got = other.columns[name]
                assert len(got) == len(values), (path, name)
                for a, b in zip(got, values, strict=True):
                    np.testing.assert_allclose(
                        np.array(a, dtype=float), np.array(b, dtype=float), atol=1e-6
                    )
    assert set(read_blueprint(rrd_of(True))) == set(read_blueprint(rrd_of(False)))


def test_column_times_round_to_the_nearest_nanosecond_as_set_time_does() -> None:
    ticks = np.arange(2000)
    stamps = ticks / 60.0
    ns = sim_time_ns(stamps).astype(np.int64)
    assert ns[246] == 4_100_000_000  # 246/60 s, which truncation makes 4.099999999 s
    assert list(ns) == [round(1e9 * float(t)) for t in stamps]


def test_iter_run_takes_a_topic_filter(small_run: Path) -> None:
    states = list(iter_run(small_run, topics=lambda t: "/robot/" in t))
    assert len(states) == 300 and all("/robot/" in x.key for x in states)
