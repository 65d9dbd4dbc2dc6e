"""The recorder against a real router and real publisher processes; files read back with mcap."""

from __future__ import annotations

import json
import subprocess
import threading
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from common import messages as m
from services.recorder.reading import read_run
from tests.conftest import PYTHON, ROOT, BusEnv, Proc, wait_for


def start_recorder(bus_env: BusEnv, out: Path, *extra: str) -> Proc:
    proc = bus_env.spawn(
        f"recorder-{out.name}", "-m", "services.recorder", "--out", str(out), *extra
    )
    with bus_env.bus() as bus:
        wait_for(
            lambda: bus.alive(bus.keys.alive("recorder")) or not proc.alive(),
            timeout=20,
            what="the recorder's liveliness token",
        )
    assert proc.alive(), proc.log()
    return proc


def only_run(out: Path) -> Path:
    runs = sorted(out.glob("*.mcap"))
    assert len(runs) == 1, runs
    return runs[0]


def test_ten_thousand_messages_from_three_publishers_are_all_recorded_in_order(
    bus_env: BusEnv, tmp_path: Path
) -> None:
    recorder = start_recorder(bus_env, tmp_path / "load")
    keys = [f"{bus_env.root}/robot/{i}/com_cmd" for i in (1, 2)] + [f"{bus_env.root}/mpc/load"]
    counts = [3334, 3333, 3333]
    loaders = [
        subprocess.Popen(
            [
                PYTHON,
                "-m",
                "benchmarks.bus_load",
                "--key",
                key,
                "--count",
                str(n),
                "--rate",
                "800",
                "--sender",
                f"load{i}",
            ],
            cwd=ROOT,
            env=bus_env.env,
            stdout=subprocess.PIPE,
            text=True,
        )
        for i, (key, n) in enumerate(zip(keys, counts, strict=True))
    ]
    outputs = [p.communicate(timeout=120)[0] for p in loaders]
    rates = [float(o.split(" at ")[1].split()[0]) for o in outputs]
    assert sum(rates) >= 2000, f"offered load too low for the test: {rates}"
    assert recorder.stop() == 0, recorder.log()

    messages, contents = read_run(only_run(tmp_path / "load"))
    for key, n in zip(keys, counts, strict=True):
        seqs = [json.loads(x.payload)["header"]["seq"] for x in messages if x.key == key]
        assert seqs == list(range(n)), (
            f"{key}: {len(seqs)} of {n}, in order: {seqs == sorted(seqs)}"
        )
    assert contents.metadata["loss"]["total_lost"] == "0"
    assert not contents.truncated
    assert "lost=0" in recorder.log()


def test_run_file_has_schemas_attachments_and_metadata(bus_env: BusEnv, tmp_path: Path) -> None:
    recorder = start_recorder(bus_env, tmp_path / "meta")
    with bus_env.bus("tester") as bus:
        pub = bus.publisher(bus.keys.com_cmd(1), m.ComCmd)
        time.sleep(0.3)
        from benchmarks.bus_load import com_cmd

        pub.put(com_cmd(pub.header(0.5, 30)))
        time.sleep(0.5)
    recorder.stop()
    path = only_run(tmp_path / "meta")
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        channel = channels[f"{bus_env.root}/robot/1/com_cmd"]
        schema = summary.schemas[channel.schema_id]
        assert (schema.name, schema.encoding, channel.message_encoding) == (
            "tandem.ComCmd",
            "jsonschema",
            "json",
        )
        assert json.loads(schema.data) == m.json_schema(m.ComCmd)
        attachments = {a.name for a in reader.iter_attachments()}
        assert "scenario.toml" in attachments
        metadata = {md.name: md.metadata for md in reader.iter_metadata()}
        assert metadata["tandem"]["eclipse-zenoh"]
        assert "--out" in metadata["tandem"]["command_line"]
        assert metadata["loss"]["total_lost"] == "0"
        _, _, message = next(iter(reader.iter_messages(topics=[channel.topic])))
        assert message.log_time == int(0.5e9)  # run time: the header's sim time
        assert abs(message.publish_time - time.time_ns()) < 60e9  # the wall clock


def test_a_second_run_never_overwrites_the_first(bus_env: BusEnv, tmp_path: Path) -> None:
    out = tmp_path / "twice"
    for _ in range(2):
        start_recorder(bus_env, out).stop()
    assert len(list(out.glob("*.mcap"))) == 2


def test_killed_recorder_leaves_a_readable_file_missing_at_most_a_second(
    bus_env: BusEnv, tmp_path: Path
) -> None:
    out = tmp_path / "killed"
    recorder = start_recorder(bus_env, out)
    key = f"{bus_env.root}/robot/2/com_cmd"
    loader = subprocess.Popen(
        [PYTHON, "-m", "benchmarks.bus_load", "--key", key, "--count", "100000", "--rate", "500"],
        cwd=ROOT,
        env=bus_env.env,
        stdout=subprocess.DEVNULL,
    )
    time.sleep(4.0)
    killed_at = time.time()
    recorder.kill9()
    loader.kill()
    loader.wait()

    path = only_run(out)
    messages, contents = read_run(path)
    assert contents.truncated
    stamps = [json.loads(x.payload)["header"]["stamp"] for x in messages if x.key == key]
    assert len(stamps) > 1000
    assert killed_at - stamps[-1] <= 1.0, f"lost the last {killed_at - stamps[-1]:.2f} s"
    # After recovery the mcap library reads it with its ordinary (seeking) reader.
    recovered = tmp_path / "recovered.mcap"
    subprocess.run(
        [PYTHON, "-m", "services.recorder.replay", str(path), "--recover", str(recovered)],
        cwd=ROOT,
        check=True,
        timeout=60,
        capture_output=True,
    )
    with open(recovered, "rb") as f:
        reader = make_reader(f)
        n = sum(1 for _ in reader.iter_messages(topics=[key]))
        assert reader.get_summary().statistics.message_count >= n
    assert n == len(stamps)
    replay = subprocess.run(
        [PYTHON, "-m", "services.recorder.replay", str(path)],
        cwd=ROOT,
        env=bus_env.env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert replay.returncode == 0, replay.stderr
    assert "truncated" in replay.stdout


def test_zenoh_cli_put_reaches_a_subscriber_and_is_recorded(
    bus_env: BusEnv, tmp_path: Path
) -> None:
    recorder = start_recorder(bus_env, tmp_path / "cli")
    got: list[m.Goal] = []
    with bus_env.bus() as bus:
        bus.subscribe(bus.keys.goal, m.Goal, lambda _k, g: got.append(g), lambda *_: None)
        time.sleep(0.3)
        result = bus_env.zenoh("put", "-k", bus.keys.goal, "-v", '{"x": 2.0, "y": 1.0, "yaw": 0.0}')
        assert result.returncode == 0, result.stderr
        wait_for(lambda: got, timeout=10, what="the goal")
    assert (got[0].x, got[0].y) == (2.0, 1.0)
    time.sleep(0.5)
    recorder.stop()
    messages, _ = read_run(only_run(tmp_path / "cli"))
    goals = [x for x in messages if x.key.endswith("/cmd/goal")]
    assert len(goals) == 1
    assert json.loads(goals[0].payload) == {"x": 2.0, "y": 1.0, "yaw": 0.0}


@pytest.fixture(scope="module")
def recorded_run(bus_env: BusEnv, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("replay-src")
    recorder = start_recorder(bus_env, out)
    key = f"{bus_env.root}/robot/1/com_cmd"
    subprocess.run(
        [PYTHON, "-m", "benchmarks.bus_load", "--key", key, "--count", "300", "--rate", "300"],
        cwd=ROOT,
        env=bus_env.env,
        check=True,
        timeout=60,
        capture_output=True,
    )
    recorder.stop()
    return only_run(out)


def test_replay_to_bus_reproduces_keys_payloads_and_order(
    bus_env: BusEnv, recorded_run: Path
) -> None:
    recorded, _ = read_run(recorded_run)
    # the run also holds the recorder's own log lines (<root>/recorder/log), not replayed here
    expected = [(x.key, x.payload) for x in recorded if "/robot/" in x.key]
    heard: list[tuple[str, bytes]] = []
    lock = threading.Lock()

    def on_sample(sample) -> None:
        with lock:
            heard.append((str(sample.key_expr), sample.payload.to_bytes()))

    with bus_env.bus("listener") as bus:
        bus.subscribe_raw(f"{bus_env.root}/robot/**", on_sample)
        time.sleep(0.3)
        replay = subprocess.run(
            [
                PYTHON,
                "-m",
                "services.recorder.replay",
                str(recorded_run),
                "--to-bus",
                "--rate",
                "4",
                "--topics",
                "/robot/",
            ],
            cwd=ROOT,
            env=bus_env.env,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert replay.returncode == 0, replay.stderr
        wait_for(lambda: len(heard) >= len(expected), timeout=10, what="all replayed messages")
    assert heard == expected


def test_replay_to_rrd_passes_rerun_verify(recorded_run: Path, tmp_path: Path) -> None:
    rrd = tmp_path / "run.rrd"
    subprocess.run(
        [PYTHON, "-m", "services.recorder.replay", str(recorded_run), "--rrd", str(rrd)],
        cwd=ROOT,
        check=True,
        timeout=120,
        capture_output=True,
    )
    rerun = str(Path(PYTHON).with_name("rerun"))
    verify = subprocess.run([rerun, "rrd", "verify", str(rrd)], capture_output=True, text=True)
    assert verify.returncode == 0, verify.stdout + verify.stderr
