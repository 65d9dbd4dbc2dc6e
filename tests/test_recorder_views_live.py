"""A real deployment's run (``tandem up --ros2``) in the viewers' own readers, and the replay's
server and player on real processes.

- the Foxglove channels decoded with their protobuf schemas: the poses and the TF against
  the recorded truth, message by message;
- the ROS 2 channels decoded by the ROS 2 decoder: against the JSON messages they come from;
- every service's log lines on ``/foxglove/log`` and ``/rosout``;
- Rerun's own ``rerun mcap convert`` of the file: the TF as transforms, the poses as poses;
- ``tandem replay --serve``: a viewer that connects 60 s after the loading still gets the
  whole recording (Rerun's gRPC client, ``rerun --save``, in place of a browser: headless
  Chromium cannot fetch Rerun's viewer assets here), and the server listens on 127.0.0.1;
- ``tandem replay --to-bus --start --end`` paused and resumed by ``cmd/replay``, with the
  clock put whatever ``--topics`` says.
"""

from __future__ import annotations

import itertools
import math
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoders
from mcap_ros2.decoder import DecoderFactory as Ros2Decoders

from common import messages as m
from common.net import free_port
from services.recorder import frames
from services.recorder.replay import stop_group
from services.recorder.ros2_names import topic as ros_topic
from tests.conftest import ROOT, BusEnv, wait_for
from tests.deployment import Launched, read_messages
from tests.rrd import read_rrd

pytestmark = pytest.mark.slow
RERUN = str(Path(sys.executable).with_name("rerun"))


class Recorded:
    def __init__(self, launched: Launched) -> None:
        self.root = launched.root
        self.path = launched.mcap()
        self.truths = read_messages(self.path, f"{self.root}/sim/truth", m.Truth)
        self.log = launched.log()

    def key(self, rel: str) -> str:
        return f"{self.root}/{rel}"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Recorded:
    launched = Launched(tmp_path_factory.mktemp("views"), ["--ros2", "--timeout", "25"], "fox")
    launched.wait(180)
    run = Recorded(launched)
    assert len(run.truths) > 300, run.log[-3000:]
    return run


def decoded(path: Path, topics: list[str]) -> dict[str, list]:
    out: dict[str, list] = {t: [] for t in topics}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[ProtobufDecoders(), Ros2Decoders()])
        for _s, channel, message, value in reader.iter_decoded_messages(
            topics=topics, log_time_order=False
        ):
            out[channel.topic].append((message.log_time, value))
    return out


def _yaw(q) -> float:
    return 2 * math.atan2(q.z, q.w)


def test_foxglove_poses_and_tf_are_the_recorded_truth(recorded: Recorded) -> None:
    views = decoded(
        recorded.path, ["/foxglove/tf", "/foxglove/robot_1/pose", "/foxglove/robot_2/pose"]
    )
    stamps = [round(t.header.stamp * 1e9) for t in recorded.truths]
    for i in (1, 2):
        poses = views[f"/foxglove/robot_{i}/pose"]
        assert [t for t, _ in poses] == stamps
        for (_, pose), truth in zip(poses, recorded.truths, strict=True):
            robot = truth.robots[i - 1]
            p = pose.pose.position
            assert (p.x, p.y, p.z) == pytest.approx(robot.com, abs=1e-9)
            assert math.remainder(_yaw(pose.pose.orientation) - robot.yaw, math.tau) == (
                pytest.approx(0, abs=1e-9)
            )
    tfs = views["/foxglove/tf"]
    assert len(tfs) == len(recorded.truths)
    for (_, tf), truth in zip(tfs, recorded.truths, strict=True):
        by_child = {t.child_frame_id: t for t in tf.transforms}
        for i, robot in enumerate(truth.robots, start=1):
            a, b = by_child[frames.odom(i)], by_child[frames.base_link(i)]
            yaw = _yaw(a.rotation)
            x = a.translation.x + math.cos(yaw) * b.translation.x - math.sin(yaw) * b.translation.y
            y = a.translation.y + math.sin(yaw) * b.translation.x + math.cos(yaw) * b.translation.y
            assert (x, y) == pytest.approx(robot.com[:2], abs=1e-9)


def test_ros2_channels_match_the_json_messages_one_by_one(recorded: Recorded) -> None:
    imu = [ros_topic(recorded.key(f"robot/{i}/sensors")) + "/imu" for i in (1, 2)]
    views = decoded(recorded.path, ["/clock", "/tf", *imu])
    clocks = read_messages(recorded.path, recorded.key("sim/clock"), m.Clock)
    assert [c.clock.sec * 10**9 + c.clock.nanosec for _, c in views["/clock"]] == [
        round(c.header.stamp * 1e9) for c in clocks
    ]
    assert len(views["/tf"]) == len(recorded.truths)
    for i, name in zip((1, 2), imu, strict=True):
        sensors = read_messages(recorded.path, recorded.key(f"robot/{i}/sensors"), m.Sensors)
        assert len(views[name]) == len(sensors) > 300
        for (log_time, got), s in zip(views[name], sensors, strict=True):
            assert log_time == round(s.header.stamp * 1e9)
            acc, gyro = got.linear_acceleration, got.angular_velocity
            assert [acc.x, acc.y, acc.z] == s.imu_acc
            assert [gyro.x, gyro.y, gyro.z] == s.imu_gyro


def test_every_services_log_reaches_foxglove_log_and_rosout(recorded: Recorded) -> None:
    views = decoded(recorded.path, ["/foxglove/log", "/rosout"])
    for service in ("planner", "central_mpc", "robot_agent.1", "robot_agent.2", "simulator"):
        lines = [x.message for _, x in views["/foxglove/log"] if x.name == service]
        assert any("service up" in line for line in lines), service
        ros = [x.msg for _, x in views["/rosout"] if x.name == ros_topic(service)[1:]]
        assert ros == lines


def test_rerun_mcap_convert_reads_the_tf_and_the_poses(recorded: Recorded, tmp_path: Path) -> None:
    rrd = tmp_path / "converted.rrd"
    subprocess.run(
        [RERUN, "mcap", "convert", str(recorded.path), "-o", str(rrd)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    scene = read_rrd(rrd)
    tf = scene["/foxglove/tf"]
    children = {c for v in tf.columns["Transform3D:child_frame"] if v is not None for c in v}
    assert children >= {
        "robot_1/odom",
        "robot_2/base_link",
        "table",
    }
    pose = scene["/foxglove/robot_1/pose"].columns["InstancePoses3D:translations"]
    drawn = [p[0] for p in pose if p is not None]
    assert len(drawn) == len(recorded.truths)
    assert drawn[-1] == pytest.approx(recorded.truths[-1].robots[0].com, abs=1e-6)
    assert "TextLog:text" in scene["/rosout"].columns


def _listening_addresses(port: int) -> set[str]:
    """Local addresses (hex, as /proc/net/tcp writes them) listening on ``port``."""
    out = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, hex_port = local.split(":")
            if state == "0A" and int(hex_port, 16) == port:
                out.add(address)
    return out


def test_served_run_reaches_a_viewer_that_connects_60_s_later(
    recorded: Recorded, tmp_path: Path
) -> None:
    grpc, web, own = free_port(), free_port(), free_port()
    out = tmp_path / "serve.log"
    server = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "services.recorder.replay",
            str(recorded.path),
            "--serve",
            "--grpc-port",
            str(grpc),
            "--web-port",
            str(web),
        ],
        cwd=ROOT,
        stdout=open(out, "wb"),  # noqa: SIM115 — the process owns it
        stderr=subprocess.STDOUT,
    )
    try:
        wait_for(lambda: "viewer: http://127.0.0.1" in out.read_text(), 120, what="the URL")
        assert _listening_addresses(grpc) == {"0100007F"}  # 127.0.0.1 only
        assert _listening_addresses(web) == {"0100007F"}
        time.sleep(60)
        late = tmp_path / "late.rrd"
        viewer = subprocess.Popen(
            [
                RERUN,
                "--bind",
                "127.0.0.1",
                "--port",
                str(own),
                "--save",
                str(late),
                f"rerun+http://127.0.0.1:{grpc}/proxy",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,  # the `rerun` script runs the binary as a child
        )
        time.sleep(15)
        stop_group(viewer)
        table = read_rrd(late)["/world/table"]
        assert len(table.sim_time_s) == len(recorded.truths)
        assert server.poll() is None, out.read_text()
    finally:
        server.terminate()  # Ctrl-C's way out: the replay stops its server's whole group
        server.wait(30)
    wait_for(lambda: not _listening_addresses(grpc), 20, what="the server to go")


def test_to_bus_plays_the_window_pauses_on_command_and_puts_the_clock(
    recorded: Recorded, bus_env: BusEnv
) -> None:
    heard: list[tuple[float, str, float]] = []
    lock = threading.Lock()

    def on_sample(sample) -> None:
        key = str(sample.key_expr)
        stamp = m.decode(sample.payload.to_bytes(), m.Clock if key.endswith("clock") else m.Truth)
        with lock:
            heard.append((time.monotonic(), key, stamp.header.stamp))

    with bus_env.bus("listener") as bus:
        bus.subscribe_raw(f"{recorded.root}/sim/*", on_sample)
        time.sleep(0.3)
        replay = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "services.recorder.replay",
                str(recorded.path),
                "--to-bus",
                "--topics",
                "/sim/truth$",
                "--start",
                "2",
                "--end",
                "5",
            ],
            cwd=ROOT,
            env=bus_env.env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
        )
        wait_for(lambda: len(heard) > 20, 30, what="the replay")
        bus.session.put(f"{recorded.root}/cmd/replay", b'{"action": "pause"}')
        time.sleep(2.0)
        bus.session.put(f"{recorded.root}/cmd/replay", b'{"action": "resume"}')
        output = replay.communicate(timeout=60)[0].decode()
    assert replay.returncode == 0, output
    truths = [s for _, k, s in heard if k.endswith("truth")]
    clocks = [s for _, k, s in heard if k.endswith("clock")]
    first = recorded.truths[0].header.stamp
    assert truths[0] == pytest.approx(first + 2, abs=0.02)
    assert truths[-1] == pytest.approx(first + 5, abs=0.02)
    assert len(truths) == len(clocks) == pytest.approx(3 * 60, abs=2)
    gaps = [b[0] - a[0] for a, b in itertools.pairwise(heard)]
    assert max(gaps) >= 1.7  # nothing went out while paused
    assert "paused" in output
