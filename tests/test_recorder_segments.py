"""A run split into segments (``--split-s``/``--split-mb``) and a killed segment's repair.

Real router, real recorder and publisher processes; files read back with the ``mcap``
library's ordinary (seeking) reader.
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import pytest
from mcap.exceptions import McapError
from mcap.reader import make_reader

from services.launcher.up import Deployment, build_parser
from services.recorder.analysis import analyse
from services.recorder.reading import read_run
from tests.conftest import PYTHON, ROOT, BusEnv, wait_for
from tests.test_recorder import start_recorder


def _load(bus_env: BusEnv, key: str, count: int, rate: float) -> subprocess.Popen:
    return subprocess.Popen(
        [
            PYTHON,
            "-m",
            "benchmarks.bus_load",
            "--key",
            key,
            "--count",
            str(count),
            "--rate",
            str(rate),
        ],
        cwd=ROOT,
        env=bus_env.env,
        stdout=subprocess.DEVNULL,
    )


def _seqs_plain(path: Path, key: str) -> list[int]:
    """The sequence numbers on ``key`` as the plain seeking ``mcap`` reader gives them."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_summary() is not None
        return [
            json.loads(msg.data)["header"]["seq"]
            for _, _, msg in reader.iter_messages(topics=[key], log_time_order=False)
        ]


def test_a_split_run_is_segments_each_read_by_the_plain_reader_and_analysed_as_one(
    bus_env: BusEnv, tmp_path: Path
) -> None:
    out = tmp_path / "split"
    recorder = start_recorder(bus_env, out, "--split-s", "0.7")
    key = f"{bus_env.root}/robot/1/com_cmd"
    _load(bus_env, key, 900, 300).wait(60)
    assert recorder.stop() == 0, recorder.log()

    segments = sorted(out.glob("*.mcap"))
    assert len(segments) >= 3, segments
    stem = segments[0].name.removesuffix("_000.mcap")
    assert [p.name for p in segments] == [f"{stem}_{i:03d}.mcap" for i in range(len(segments))]
    seqs = [s for path in segments for s in _seqs_plain(path, key)]
    assert seqs == list(range(900))
    for path in segments:  # each is a run file of its own: schemas, attachments, metadata
        with open(path, "rb") as f:
            reader = make_reader(f)
            assert "scenario.toml" in {a.name for a in reader.iter_attachments()}
            assert "tandem" in {md.name for md in reader.iter_metadata()}
    messages, contents = read_run(segments[1])  # any segment names the whole run
    assert [json.loads(x.payload)["header"]["seq"] for x in messages if x.key == key] == seqs
    assert contents.files == segments and not contents.truncated
    report = analyse(segments[0])
    assert report.keys[key] == 900 and report.lost == 0


def test_split_by_size_starts_a_new_segment_past_the_size(bus_env: BusEnv, tmp_path: Path) -> None:
    out = tmp_path / "bysize"
    recorder = start_recorder(bus_env, out, "--split-mb", "0.05", "--flush-interval", "0.1")
    key = f"{bus_env.root}/robot/2/com_cmd"
    _load(bus_env, key, 3000, 1000).wait(60)
    assert recorder.stop() == 0, recorder.log()
    segments = sorted(out.glob("*.mcap"))
    assert len(segments) >= 2, segments
    assert [s for path in segments for s in _seqs_plain(path, key)] == list(range(3000))


def test_a_killed_split_recorder_costs_only_its_open_segment_and_recover_repairs_that(
    bus_env: BusEnv, tmp_path: Path
) -> None:
    out = tmp_path / "killed"
    recorder = start_recorder(bus_env, out, "--split-s", "1.5", "--flush-interval", "0.1")
    key = f"{bus_env.root}/robot/2/com_cmd"
    loader = _load(bus_env, key, 100000, 400)
    wait_for(lambda: len(list(out.glob("*.mcap"))) >= 3, timeout=30, what="a third segment")
    time.sleep(0.6)  # chunks of the third segment are on disk, its summary is not
    recorder.kill9()
    loader.kill()
    loader.wait()

    segments = sorted(out.glob("*.mcap"))
    assert len(segments) >= 3, segments
    *closed, current = segments
    seqs = [s for path in closed for s in _seqs_plain(path, key)]
    assert seqs == list(range(len(seqs))) and len(seqs) > 500
    with pytest.raises((McapError, EOFError, ValueError)), open(current, "rb") as f:
        make_reader(f).get_summary()  # the open segment has no summary yet
    repaired = tmp_path / "repaired.mcap"
    result = subprocess.run(
        [PYTHON, "-m", "services.recorder.replay", str(current), "--recover", str(repaired)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr
    tail = _seqs_plain(repaired, key)
    assert tail and tail == list(range(len(seqs), len(seqs) + len(tail)))


def test_tandem_up_passes_the_split_options_to_the_recorder(tmp_path: Path) -> None:
    args = build_parser().parse_args(
        ["--out", str(tmp_path), "--split-s", "30", "--split-mb", "64"]
    )
    deployment = Deployment(args, args.scenario)
    (recorder,) = [c for c in deployment.children if c.name == "recorder"]
    assert "--split-s=30.0" in recorder.argv and "--split-mb=64.0" in recorder.argv
