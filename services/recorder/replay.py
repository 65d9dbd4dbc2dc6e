"""Replay a recorded run: to Rerun (``--rrd``, ``--spawn``, ``--serve``) or back onto the bus.

``tandem replay RUN.mcap --rrd OUT.rrd`` converts with the same mapping the live recorder
uses (:mod:`services.recorder.rerun_mapping`). ``--to-bus [--rate R] [--loop] [--topics REGEX]``
republishes every message on its key at the recorded pace (``log_time``), like
``ros2 bag play``, so any service can be re-run against recorded inputs. Files whose
recorder was killed (no summary) replay up to their last complete chunk.
"""

from __future__ import annotations

import argparse
import re
import signal
import time
from pathlib import Path

from common import config as cfg
from common.bus import Bus, BusConfig
from common.keys import Keys, root_from_env
from common.logs import get_logger
from services.recorder.reading import RunContents, iter_run, read_run, recover
from services.recorder.rerun_sink import (
    DEFAULT_GRPC_PORT,
    DEFAULT_WEB_PORT,
    RerunTarget,
    RerunWorker,
    open_stream,
)


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    parser = parser or argparse.ArgumentParser(prog="tandem replay", description=__doc__)
    parser.add_argument("run", type=Path, help="the recorded .mcap")
    out = parser.add_argument_group("to Rerun")
    out.add_argument("--rrd", type=Path, help="write an .rrd file")
    out.add_argument("--spawn", action="store_true", help="spawn a Rerun viewer")
    out.add_argument("--serve", action="store_true", help="serve gRPC + the web viewer")
    out.add_argument("--grpc-port", type=int, default=DEFAULT_GRPC_PORT)
    out.add_argument("--web-port", type=int, default=DEFAULT_WEB_PORT)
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


def to_rerun(path: Path, target: RerunTarget) -> int:
    """Log every message of the run to Rerun; returns how many were logged."""
    log = get_logger("replay")
    messages, contents = read_run(path)
    rec = open_stream(target, recording_id=path.stem)
    assert rec is not None
    worker = RerunWorker(rec, Keys(_root_of(messages)), log, scenario_of(contents))
    for msg in messages:
        worker.log_now(msg.key, msg.payload)
    worker.close()
    log.info(
        "replayed to rerun", file=str(path), logged=worker.logged, truncated=contents.truncated
    )
    return worker.logged


def _root_of(messages: list) -> str:
    return messages[0].key.split("/", 1)[0] if messages else root_from_env()


def to_bus(path: Path, rate: float, loop: bool, topics: str | None) -> int:
    """Republish the run on the bus at ``rate`` × recorded pace; returns messages sent."""
    log = get_logger("replay")
    pattern = re.compile(topics) if topics else None
    sent = 0
    with Bus(BusConfig.from_env(), sender="replay") as bus:
        while True:
            start_wall = time.monotonic()
            first_ns: int | None = None
            contents = RunContents()
            for msg in iter_run(path, contents):
                if pattern is not None and not pattern.search(msg.key):
                    continue
                if "/alive/" in msg.key:
                    continue  # liveliness is a token, not a publication
                if first_ns is None:
                    first_ns = msg.log_time_ns
                if rate > 0:
                    due = start_wall + (msg.log_time_ns - first_ns) / 1e9 / rate
                    delay = due - time.monotonic()
                    if delay > 0:
                        time.sleep(delay)
                bus.session.put(msg.key, msg.payload)
                sent += 1
            if not loop:
                break
    log.info("replayed to bus", file=str(path), sent=sent)
    return sent


def run(args: argparse.Namespace) -> int:
    if not args.run.exists():
        raise SystemExit(f"tandem replay: {args.run}: no such file")
    did = False
    if args.recover:
        n = recover(args.run, args.recover)
        get_logger("replay").info("recovered", file=str(args.recover), messages=n)
        did = True
    if args.rrd:
        to_rerun(args.run, RerunTarget("save", str(args.rrd)))
        did = True
    if args.spawn:
        to_rerun(args.run, RerunTarget("spawn"))
        did = True
    if args.serve:
        to_rerun(args.run, RerunTarget("serve", None, args.grpc_port, args.web_port))
        did = True
        get_logger("replay").info("serving; Ctrl-C to stop", web_port=args.web_port)
        signal.signal(signal.SIGINT, signal.default_int_handler)  # even if started ignored
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    if args.to_bus:
        to_bus(args.run, args.rate, args.loop, args.topics)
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
