"""Replay a recorded run: to Rerun (``--rrd``, ``--spawn``, ``--serve``) or back onto the bus.

``tandem replay RUN.mcap --rrd OUT.rrd`` draws the scene the live recorder draws
(:mod:`services.recorder.rerun_mapping`), sent as columns (:mod:`services.recorder.rerun_batch`),
with a progress line on stderr. ``--serve`` starts Rerun's own server (the ``rerun`` CLI,
bound to 127.0.0.1 unless ``--bind`` says otherwise), sends it the run, prints the viewer's
URL and keeps the recording there until Ctrl-C, so a browser opened any time later gets it.
``--to-bus [--rate R] [--start S] [--end S] [--loop] [--topics REGEX] [--no-clock]``
republishes every message on its key at the recorded pace of run time
(:mod:`services.recorder.bus_player`), like ``ros2 bag play``; the space bar (on a terminal)
or a put on ``<root>/cmd/replay`` (``{"action": "pause"|"resume"|"toggle"}``) pauses and
resumes it. Files whose recorder was killed (no summary) replay up to their last complete
chunk.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import signal
import subprocess
import sys
import time
import urllib.parse
from pathlib import Path

import msgspec

from common import config as cfg
from common import messages as m
from common.bus import Bus, BusConfig
from common.keys import Keys, root_from_env
from common.logs import get_logger
from common.net import port_open
from services.recorder.bus_player import Player, keyboard
from services.recorder.reading import RunContents, iter_run, read_run, recover
from services.recorder.rerun_batch import VIEWS, ColumnLogger
from services.recorder.rerun_mapping import RerunMapper
from services.recorder.rerun_sink import (
    DEFAULT_GRPC_PORT,
    DEFAULT_WEB_PORT,
    RerunTarget,
    open_stream,
)

DRAWN = frozenset(
    {m.Truth, m.RobotState, m.MpcPlan, m.Path, m.Footsteps, m.PlannerFootsteps, m.Error}
)
"""The message types the Rerun scene draws (the rest are not decoded)."""
PROGRESS_EVERY_S = 1.0
"""A progress line on stderr at most this often, wall s."""


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    parser = parser or argparse.ArgumentParser(prog="tandem replay", description=__doc__)
    parser.add_argument("run", type=Path, help="the recorded .mcap")
    out = parser.add_argument_group("to Rerun")
    out.add_argument("--rrd", type=Path, help="write an .rrd file")
    out.add_argument("--spawn", action="store_true", help="spawn a Rerun viewer")
    out.add_argument(
        "--serve", action="store_true", help="serve the run to web viewers until Ctrl-C"
    )
    out.add_argument("--grpc-port", type=int, default=DEFAULT_GRPC_PORT)
    out.add_argument("--web-port", type=int, default=DEFAULT_WEB_PORT)
    out.add_argument(
        "--bind", default="127.0.0.1", help="--serve: address to listen on (default 127.0.0.1)"
    )
    out.add_argument(
        "--server-memory-limit",
        default="2GiB",
        help="--serve: memory the server keeps the recording in (Rerun's syntax)",
    )
    parser.add_argument(
        "--recover",
        type=Path,
        metavar="OUT.mcap",
        help="rewrite a killed recorder's file as a complete MCAP",
    )
    bus = parser.add_argument_group("to the bus")
    bus.add_argument("--to-bus", action="store_true", help="republish on Zenoh")
    bus.add_argument(
        "--rate", type=float, default=1.0, help="speed factor (0: as fast as possible)"
    )
    bus.add_argument("--loop", action="store_true", help="start over at the end")
    bus.add_argument("--topics", help="only keys matching this regular expression")
    bus.add_argument(
        "--start", type=float, default=0.0, help="from S seconds of run time after its start"
    )
    bus.add_argument("--end", type=float, help="up to S seconds of run time after its start")
    bus.add_argument(
        "--clock",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="put the recorded sim/clock whatever --topics says (default on)",
    )
    return parser


def scenario_of(contents: RunContents) -> cfg.Scenario | None:
    """The run's scenario from its attachment, if it has a valid one."""
    import tomllib

    data = contents.attachments.get("scenario.toml")
    if data is None:
        return None
    try:
        return cfg.scenario_from_dict(tomllib.loads(data.decode()))
    except (cfg.ConfigError, tomllib.TOMLDecodeError, UnicodeDecodeError):
        return None


def _root_of(path: Path) -> str:
    for msg in iter_run(path):
        if not msg.key.startswith("/"):
            return msg.key.split("/", 1)[0]
    return root_from_env()


def log_run(path: Path, target: RerunTarget, *, progress: bool = True) -> int:
    """Log the run's scene to Rerun; returns how many messages were drawn."""
    log = get_logger("replay")
    began = time.monotonic()
    keys = Keys(_root_of(path))
    rec = open_stream(target, recording_id=path.stem)
    assert rec is not None
    mapper = RerunMapper(rec, keys)
    contents = RunContents()
    columns = ColumnLogger(rec, mapper)
    drawn, skipped, last_note = 0, 0, began

    def topic_drawn(topic: str) -> bool:
        return keys.message_type(topic) in DRAWN

    for msg in iter_run(path, contents, topics=topic_drawn):
        kind = keys.message_type(msg.key)
        assert kind is not None
        view = VIEWS.get(kind)
        try:
            columns.add(msg.key, view.decode(msg.payload) if view else m.decode(msg.payload, kind))
        except (m.DecodeError, msgspec.ValidationError, msgspec.DecodeError):
            skipped += 1
            continue
        drawn += 1
        now = time.monotonic()
        if progress and now - last_note >= PROGRESS_EVERY_S:
            last_note = now
            print(
                f"replay: read {drawn} messages, run time {msg.log_time_ns / 1e9:.1f} s",
                file=sys.stderr,
                flush=True,
            )
    scenario = scenario_of(contents)
    if scenario is not None:
        mapper.log_scenario(scenario)
    columns.flush()
    rec.flush()
    if target.mode == "save":
        rec.disconnect()
    log.info(
        "replayed to rerun",
        file=str(path),
        drawn=drawn,
        skipped=skipped,
        truncated=contents.truncated,
        seconds=round(time.monotonic() - began, 2),
    )
    return drawn


def viewer_url(web_port: int, grpc_port: int, host: str = "127.0.0.1") -> str:
    """The web viewer's address with the recording's source in it."""
    source = f"rerun+http://{host}:{grpc_port}/proxy"
    return f"http://{host}:{web_port}/?url={urllib.parse.quote(source, safe='')}"


def serve(path: Path, args: argparse.Namespace) -> int:
    """Rerun's server (the ``rerun`` CLI) holding the run for web viewers until Ctrl-C."""
    log = get_logger("replay")
    rerun = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    server = subprocess.Popen(
        [
            rerun,
            "--serve-web",
            "--bind",
            args.bind,
            "--port",
            str(args.grpc_port),
            "--web-viewer-port",
            str(args.web_port),
            "--server-memory-limit",
            args.server_memory_limit,
        ],
        stdout=subprocess.DEVNULL,
        start_new_session=True,  # its own group: the `rerun` script runs the binary as a child
    )
    host = "127.0.0.1" if args.bind in ("127.0.0.1", "0.0.0.0", "::") else args.bind
    try:
        deadline = time.monotonic() + 30
        while not port_open(args.grpc_port, host) and server.poll() is None:
            if time.monotonic() > deadline:
                raise SystemExit("tandem replay --serve: the rerun server did not start")
            time.sleep(0.1)
        if server.poll() is not None:
            raise SystemExit(f"tandem replay --serve: rerun exited ({server.returncode})")
        url = f"rerun+http://{host}:{args.grpc_port}/proxy"
        log_run(path, RerunTarget("connect", url))
        print(f"viewer: {viewer_url(args.web_port, args.grpc_port, host)}", flush=True)
        log.info("serving; Ctrl-C to stop", bind=args.bind, grpc_port=args.grpc_port)
        signal.signal(signal.SIGINT, signal.default_int_handler)  # even if started ignored
        signal.signal(signal.SIGTERM, signal.default_int_handler)
        try:
            while server.poll() is None:
                time.sleep(0.5)
        except KeyboardInterrupt:
            pass
    finally:
        stop_group(server)
    return 0


def stop_group(proc: subprocess.Popen) -> None:
    """Stop ``proc`` and its process group (it leads one: the ``rerun`` script and the binary
    it runs): SIGTERM, then SIGKILL to whatever is left after 10 s."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGTERM)
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        proc.poll()
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            return  # the whole group is gone
        time.sleep(0.1)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()


def to_bus(
    path: Path,
    rate: float,
    loop: bool,
    topics: str | None,
    start_s: float = 0.0,
    end_s: float | None = None,
    clock: bool = True,
) -> int:
    """Republish the run on the bus at ``rate`` × recorded pace; returns messages sent."""
    log = get_logger("replay")
    keys = Keys(_root_of(path))
    with Bus(BusConfig.from_env(), sender="replay") as bus:
        player = Player(
            bus.session.put,
            rate=rate,
            start_s=start_s,
            end_s=end_s,
            topics=topics,
            clock_key=keys.clock if clock else None,
        )
        actions = {"pause": player.pause, "resume": player.resume, "toggle": player.toggle}

        def on_command(_key: str, cmd: m.ReplayCmd) -> None:
            actions[cmd.action]()
            log.info("replay " + ("paused" if player.paused else "playing"), by="cmd/replay")

        bus.subscribe(keys.replay_cmd, m.ReplayCmd, on_command, lambda *_: None)
        keyboard(player)
        signal.signal(signal.SIGINT, lambda *_: player.stop())
        while True:
            player.play(msg for msg in iter_run(path) if not msg.key.startswith("/"))
            if not loop or player._stopped.is_set():
                break
    log.info(
        "replayed to bus", file=str(path), sent=player.sent, paused_s=round(player.paused_s, 1)
    )
    return player.sent


def run(args: argparse.Namespace) -> int:
    if not args.run.exists():
        raise SystemExit(f"tandem replay: {args.run}: no such file")
    did = False
    if args.recover:
        n = recover(args.run, args.recover)
        get_logger("replay").info("recovered", file=str(args.recover), messages=n)
        did = True
    if args.rrd:
        log_run(args.run, RerunTarget("save", str(args.rrd)))
        did = True
    if args.spawn:
        log_run(args.run, RerunTarget("spawn"))
        did = True
    if args.serve:
        serve(args.run, args)
        did = True
    if args.to_bus:
        to_bus(args.run, args.rate, args.loop, args.topics, args.start, args.end, args.clock)
        did = True
    if not did:
        messages, contents = read_run(args.run)
        keys = sorted({msg.key for msg in messages})
        print(
            f"{args.run}: {len(messages)} messages on {len(keys)} keys"
            f"{' (truncated: recorder was killed)' if contents.truncated else ''}"
        )
        for key in keys:
            print(f"  {key}: {sum(1 for msg in messages if msg.key == key)}")
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(build_parser().parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
