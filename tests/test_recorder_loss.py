"""What the recorder counts as lost, and what it cannot check: real router, real recorder."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

from benchmarks.bus_load import com_cmd
from common import messages as m
from services.recorder.analysis import analyse
from services.recorder.reading import read_run
from tests.conftest import BusEnv, wait_for
from tests.test_recorder import only_run, start_recorder


def _recorder_status(bus_env: BusEnv) -> m.Status | None:
    with bus_env.bus("asker") as bus:
        for _, payload, ok in bus.get(bus.keys.status("recorder"), timeout=3.0):
            if ok:
                return m.decode(payload, m.Status)
    return None


def test_a_payload_nested_a_thousand_levels_deep_is_stored_raw_and_recording_goes_on(
    bus_env: BusEnv, tmp_path: Path
) -> None:
    out = tmp_path / "deep"
    recorder = start_recorder(bus_env, out)
    key = f"{bus_env.root}/robot/1/com_cmd"
    deep = b'{"extra": ' + b"[" * 1000 + b"]" * 1000 + b"}"
    with bus_env.bus("deep") as bus:
        pub = bus.publisher(key, m.ComCmd)
        time.sleep(0.3)
        bus.session.put(key, deep)
        for _ in range(50):
            pub.put(com_cmd(pub.header(1.0, 60)))
        time.sleep(1.0)
    status = _recorder_status(bus_env)
    assert status is not None and status.counters.get("recorded", 0) >= 51, status
    assert recorder.stop() == 0, recorder.log()
    messages, contents = read_run(only_run(out))
    on_key = [x.payload for x in messages if x.key == key]
    assert on_key[0] == deep
    assert [json.loads(p)["header"]["seq"] for p in on_key[1:]] == list(range(50))
    assert contents.metadata["loss"][f"unreadable:{key}"] == "1"


def test_a_writer_failure_ends_the_recorder_with_status_1_and_says_why(
    bus_env: BusEnv, tmp_path: Path
) -> None:
    out = tmp_path / "gone"
    recorder = start_recorder(bus_env, out, "--split-s", "0.5")
    errors: list[m.Error] = []
    with bus_env.bus("watcher") as bus:
        bus.subscribe(bus.keys.error("recorder"), m.Error, lambda _k, e: errors.append(e), print)
        time.sleep(0.3)
        shutil.rmtree(out)  # the next segment cannot be opened
        wait_for(lambda: not recorder.alive(), timeout=20, what="the recorder to exit")
        wait_for(lambda: errors, timeout=5, what="the recorder's error message")
    assert recorder.popen.returncode == 1, recorder.log()
    assert "writer failed" in errors[0].reason
    assert "FileNotFoundError" in recorder.log()


def test_loss_is_counted_per_publishing_session_not_per_sender_name(
    bus_env: BusEnv, tmp_path: Path
) -> None:
    out = tmp_path / "sessions"
    recorder = start_recorder(bus_env, out)
    key = f"{bus_env.root}/robot/2/com_cmd"
    with bus_env.bus("robot_agent.2") as first, bus_env.bus("robot_agent.2") as second:
        pubs = [first.publisher(key, m.ComCmd), second.publisher(key, m.ComCmd)]
        for _ in range(1000):  # the second one has run for a while (another run's service)
            pubs[1].header(0.0, 0)
        time.sleep(0.3)
        for i in range(200):  # interleaved: the same sender name, two sessions
            for pub in pubs:
                header = pub.header(i / 60, i)
                if not (pub is pubs[0] and i == 100):  # one real gap, in the first session
                    pub.put(com_cmd(header))
        time.sleep(1.0)
    assert recorder.stop() == 0, recorder.log()
    _, contents = read_run(only_run(out))
    loss = contents.metadata["loss"]
    assert loss["total_lost"] == "1", loss
    (name,) = [k for k in loss if k.startswith("lost:")]
    assert name.startswith(f"lost:{key}#")
    assert "lost=1" in recorder.log()


def test_messages_without_sequence_numbers_are_named_in_the_run_summary(
    bus_env: BusEnv, tmp_path: Path
) -> None:
    out = tmp_path / "unchecked"
    recorder = start_recorder(bus_env, out)
    key = f"{bus_env.root}/cmd/goal"
    with bus_env.bus("user") as bus:
        time.sleep(0.3)
        for _ in range(7):
            bus.session.put(key, b'{"x": 1.0, "y": 0.0, "yaw": 0.0}')
        time.sleep(1.0)
    assert recorder.stop() == 0, recorder.log()
    report = analyse(only_run(out))
    assert report.unchecked == {key: 7}
    assert report.lost == 0
    assert f"no sequence numbers to check on 7 messages: {key} (7)" in report.lines()


def test_the_run_summary_leaves_out_a_recorded_payload_not_of_its_keys_type(tmp_path: Path) -> None:
    """A refused input is recorded as it came; the analysis counts it and goes on."""
    from mcap.writer import Writer

    from services.recorder.analysis import analyse

    path = tmp_path / "run.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        schema = w.register_schema("RobotState", "jsonschema", b"{}")
        ch = w.register_channel("t/robot/2/state", "json", schema)
        for k, payload in enumerate((b"\x00garbage", b"[" * 1000 + b"]" * 1000)):
            w.add_message(ch, log_time=k, data=payload, publish_time=k)
        w.finish()
    report = analyse(path)
    assert report.unreadable == {"t/robot/2/state": 2}
    assert any("not of their key's type" in line for line in report.lines())
