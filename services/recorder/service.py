"""The recorder: every message under ``<root>/**`` into one MCAP per run, and into Rerun.

``tandem record --out runs/ [--split-s S] [--split-mb MB] [--no-foxglove] [--ros2] [--rerun
spawn|connect URL|serve|save FILE|none]``

Besides the JSON channels (the record), the file carries Foxglove's well-known schemas
(:mod:`services.recorder.foxglove`, on by default) and, with ``--ros2``, ROS 2 standard
types in CDR (:mod:`services.recorder.ros2`), derived as each message is written.

Samples wait in zenoh's own FIFO (no Python runs on zenoh's receiving thread per message;
a full FIFO holds up this session, and the router drops what it cannot queue for it, which
the loss count sees as gaps); a writer thread takes them from there into
:class:`~services.recorder.mcap_run.RunWriter`, which closes a chunk at least every
``--flush-interval`` seconds. Liveliness changes are recorded too, as
``{"alive": true|false}`` on the ``<root>/alive/<service>`` key. On SIGINT/SIGTERM the
writer empties both queues, the subscription is closed, the loss counts are written and the
file finished.

Failures never pass silently:

- the disk full (``ENOSPC``/``EDQUOT``): recording stops with an error on
  ``<root>/recorder/error`` and in the log; the recorder stays up (the run goes on), keeps
  taking samples off the bus and counts each as lost (``missed``), and exits 1 at the end;
- any other error in the writer thread: logged with its traceback, on ``…/error``, the file
  finished as far as it goes, and the process stops at once with status 1, so the launcher
  sees it.
"""

from __future__ import annotations

import argparse
import errno
import importlib.metadata
import json
import platform
import queue
import sys
import threading
import time
import traceback
from collections.abc import Callable
from pathlib import Path

import zenoh

from common import config as cfg
from common import messages as m
from common.keys import Keys
from common.runtime import Service
from services.recorder.extra import ExtraChannels
from services.recorder.mcap_run import RunWriter
from services.recorder.rerun_sink import (
    DEFAULT_GRPC_PORT,
    DEFAULT_WEB_PORT,
    RerunTarget,
    RerunWorker,
    open_stream,
)
from services.recorder.segments import new_run_stem

ROBOT_MODEL = Path(__file__).resolve().parents[2] / "common" / "assets" / "robot.xml"
_PACKAGES = (
    "tandem",
    "eclipse-zenoh",
    "mujoco",
    "pin",
    "piqp",
    "rerun-sdk",
    "mcap",
    "msgspec",
    "foxglove-schemas-protobuf",
    "protobuf",
    "rosbags",
)


def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    parser = parser or argparse.ArgumentParser(prog="tandem record", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("runs"), help="directory for the MCAP")
    parser.add_argument("--scenario", type=Path, help="scenario file (attached to the run)")
    parser.add_argument(
        "--rerun",
        nargs="+",
        default=["none"],
        metavar="MODE",
        help="spawn | connect URL | serve | save FILE | none (default none)",
    )
    parser.add_argument("--grpc-port", type=int, default=DEFAULT_GRPC_PORT)
    parser.add_argument("--web-port", type=int, default=DEFAULT_WEB_PORT)
    parser.add_argument(
        "--flush-interval", type=float, default=0.5, help="close a chunk at least this often, s"
    )
    parser.add_argument("--prefix", default="run", help="file name prefix")
    parser.add_argument(
        "--split-s", type=_positive, help="start a new segment <run>_NNN.mcap every S wall seconds"
    )
    parser.add_argument(
        "--split-mb", type=_positive, help="start a new segment once the current one has MB MiB"
    )
    parser.add_argument(
        "--foxglove",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also write Foxglove well-known schemas (protobuf): TF, 3D scene, poses, logs",
    )
    parser.add_argument(
        "--ros2",
        action=argparse.BooleanOptionalAction,
        default=False,
        help="also write ROS 2 standard types (CDR): /tf, /clock, /rosout, sensors, markers",
    )
    return parser


def extra_channels(
    args: argparse.Namespace, keys: Keys, scenario: cfg.Scenario | None
) -> tuple[ExtraChannels, ...]:
    """The derived channel sets the flags ask for."""
    out: list[ExtraChannels] = []
    if getattr(args, "foxglove", False):
        from services.recorder.foxglove import FoxgloveChannels

        out.append(FoxgloveChannels(keys, scenario))
    if getattr(args, "ros2", False):
        from services.recorder.ros2 import Ros2Channels

        out.append(Ros2Channels(keys, scenario))
    return tuple(out)


SAMPLE_QUEUE = 1 << 16
"""Samples zenoh holds for the writer thread (:meth:`common.bus.Bus.fifo`)."""
IDLE_POLL_S = 0.005
"""How long the writer sleeps when nothing is queued, s."""
STORAGE_FULL = (errno.ENOSPC, errno.EDQUOT)
"""Write errors that stop the recording but not the recorder."""


def source_of(sample: zenoh.Sample) -> tuple[str | None, int | None]:
    """The publishing entity (``zid/eid``) and its sequence number, if the sample says."""
    info = sample.source_info
    if info is None:
        return None, None
    ident = info.source_id
    return f"{ident.zid}/{ident.eid}", info.source_sn


class Recorder:
    """Bus → queue → MCAP (+ Rerun). Construct, :meth:`start`, then :meth:`close`."""

    def __init__(self, svc: Service, args: argparse.Namespace, scenario_text: bytes) -> None:
        self.svc = svc
        split_bytes = int(args.split_mb * (1 << 20)) if args.split_mb else None
        run = new_run_stem(args.out, args.prefix, segmented=bool(args.split_s or split_bytes))
        attachments = {"scenario.toml": ("application/toml", scenario_text)}
        if ROBOT_MODEL.exists():
            attachments["robot.xml"] = ("application/xml", ROBOT_MODEL.read_bytes())
        self.writer = RunWriter(
            run,
            svc.keys,
            metadata={
                **versions(),
                "command_line": " ".join(sys.argv),
                "scenario": svc.scenario.name,
                "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "root": svc.keys.root,
            },
            attachments=attachments,
            flush_interval_s=args.flush_interval,
            split_s=args.split_s,
            split_bytes=split_bytes,
            extras=extra_channels(args, svc.keys, svc.scenario),
        )
        self.path = self.writer.path
        target = RerunTarget.parse(args.rerun, args.grpc_port, args.web_port)
        rec = open_stream(target, recording_id=run.name)
        self.rerun = RerunWorker(rec, svc.keys, svc.log, svc.scenario) if rec else None
        self._queue: queue.SimpleQueue[tuple[str, bytes, int] | None] = queue.SimpleQueue()
        """Liveliness changes, recorded as the recorder's own records."""
        self._thread = threading.Thread(target=self._drain, name="mcap-writer", daemon=True)
        self._error_pub = svc.publisher(svc.keys.error(svc.name), m.Error)
        self.recording = True
        """False once the disk was full: samples are then counted as missed, not written."""
        self.failure: BaseException | None = None
        """What killed the writer thread (None while it works)."""

    def start(self) -> None:
        self._sub = self.svc.bus.fifo(self.svc.keys.everything, SAMPLE_QUEUE)
        self._thread.start()
        self._alive = self.svc.bus.watch_liveliness(self.svc.keys.alive_all, self._on_alive)
        self.svc.log.info("recording", file=str(self.path))

    def _on_alive(self, key: str, alive: bool) -> None:
        self._queue.put((key, json.dumps({"alive": alive}).encode(), time.time_ns()))

    def _drain(self) -> None:
        try:
            self._drain_until_stopped()
        except BaseException as exc:  # any failure here ends the process, loudly
            self.failure = exc
            self._report("writer failed", f"{exc!r}", traceback.format_exc())
            self.svc.request_stop("the MCAP writer failed")

    def _drain_until_stopped(self) -> None:
        idle = min(IDLE_POLL_S, self.writer.flush_interval_s / 4)
        while True:
            sample = self._sub.try_recv()
            if sample is not None:
                self._record_sample(sample)
                continue
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                if self.recording:
                    self._guarded(self.writer.maybe_flush)
                time.sleep(idle)
                continue
            if item is None:  # stopping: what zenoh still holds is written, then done
                while (sample := self._sub.try_recv()) is not None:
                    self._record_sample(sample)
                return
            key, payload, t_ns = item
            self._record(key, payload, t_ns, own=True)

    def _record_sample(self, sample: zenoh.Sample) -> None:
        source, seq = source_of(sample)
        self._record(str(sample.key_expr), sample.payload.to_bytes(), time.time_ns(), source, seq)

    def _record(
        self,
        key: str,
        payload: bytes,
        t_ns: int,
        source: str | None = None,
        seq: int | None = None,
        *,
        own: bool = False,
    ) -> None:
        if not self.recording:
            self.writer.loss.missed += 1
            return
        self._guarded(lambda: self.writer.write(key, payload, t_ns, source, seq, own=own))
        if not self.recording:
            self.writer.loss.missed += 1
            return
        self.svc.counters["recorded"] += 1
        if self.rerun is not None:
            self.rerun.submit(key, payload)

    def _guarded(self, write: Callable[[], None]) -> None:
        """Run one file operation; a full disk stops the recording (the rest raises)."""
        try:
            write()
        except OSError as exc:
            if exc.errno not in STORAGE_FULL:
                raise
            self.recording = False
            self.writer.abandon()
            self._report("recording stopped: disk full", f"{exc!r} writing {exc.filename or ''}")

    def _report(self, what: str, reason: str, trace: str = "") -> None:
        """Log an error of the recorder itself and say it on ``<root>/recorder/error``."""
        self.svc.log.error(what, file=str(self.writer.paths[-1]), reason=reason, trace=trace)
        self.svc.counters["errors"] += 1
        self.svc.last_error = f"{what}: {reason}"[:2000]
        try:
            self._error_pub.put(
                m.Error(
                    header=self._error_pub.header(0.0, self.svc.tick),
                    service=self.svc.name,
                    key=str(self.writer.paths[-1])[:512],
                    reason=f"{what}: {reason}"[:2000],
                    payload_excerpt="",
                )
            )
        except Exception as exc:  # the session may be closing; the log has it
            self.svc.log.error("could not publish error", reason=repr(exc))

    @property
    def ok(self) -> bool:
        """The whole run is on disk (no writer failure, no full disk)."""
        return self.failure is None and self.recording

    def close(self) -> None:
        """Stop listening, write what is queued, finish the file."""
        alive = getattr(self, "_alive", None)
        if alive is not None:
            alive.undeclare()
        self._queue.put(None)
        if self._thread.is_alive():
            self._thread.join()
        sub = getattr(self, "_sub", None)
        if sub is not None:
            sub.undeclare()
        if self.recording:
            try:
                self.writer.close()
            except Exception as exc:  # the file stays as far as it got; recover repairs it
                self.failure = self.failure or exc
                self.writer.abandon()
                self.svc.log.error("could not finish the file", reason=repr(exc))
        loss = self.writer.loss
        self.svc.log.info(
            "run written" if self.ok else "run incomplete",
            file=str(self.path),
            files=len(self.writer.paths),
            messages=self.writer.count,
            lost=loss.total_lost,
            unchecked=loss.total_unchecked,
            **{f"{k}_messages": v for k, v in sorted(self.writer.extra_count.items())},
            **{f"{k}_errors": v for k, v in sorted(self.writer.extra_errors.items())},
        )
        for name, count in sorted(loss.lost.items()):
            if count:
                self.svc.log.warning("messages lost", publisher=name, lost=count)
        if loss.missed:
            self.svc.log.warning("messages not written", missed=loss.missed)
        for key, count in sorted(loss.unchecked.items()):
            self.svc.log.info("no sequence numbers to check", key=key, messages=count)
        if self.rerun is not None:
            self.rerun.close()


def run(args: argparse.Namespace) -> int:
    scenario_path = args.scenario or cfg.DEFAULT_SCENARIO
    scenario = cfg.load_scenario(scenario_path)
    with Service("recorder", scenario, background=True) as svc:
        recorder = Recorder(svc, args, Path(scenario_path).read_bytes())
        recorder.start()
        svc.start()
        while svc.running:
            svc.wait(0.5)
            loss = recorder.writer.loss
            svc.counters["lost"] = loss.total_lost
            svc.counters["unchecked"] = loss.total_unchecked
            if not recorder.recording:
                svc.state = "disk_full"
        recorder.close()
    return 0 if recorder.ok else 1


def main(argv: list[str] | None = None) -> int:
    return run(build_parser().parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
