"""The recorder: every message under ``<root>/**`` into one MCAP per run, and into Rerun.

``tandem record --out runs/ [--rerun spawn|connect URL|serve|save FILE|none]``

Samples wait in zenoh's own FIFO (no Python runs on zenoh's receiving thread per message;
a full FIFO makes zenoh wait, it never drops); a writer thread takes them from there into
:class:`~services.recorder.mcap_run.RunWriter`, which closes a chunk at least every
``--flush-interval`` seconds. Liveliness changes are recorded too, as
``{"alive": true|false}`` on the ``<root>/alive/<service>`` key. On SIGINT/SIGTERM the
writer empties both queues, the subscription is closed, the loss counts are written and the
file finished.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import platform
import queue
import sys
import threading
import time
from pathlib import Path

from common import config as cfg
from common.runtime import Service
from services.recorder.mcap_run import RunWriter, new_run_path
from services.recorder.rerun_sink import (
    DEFAULT_GRPC_PORT,
    DEFAULT_WEB_PORT,
    RerunTarget,
    RerunWorker,
    open_stream,
)

ROBOT_MODEL = Path(__file__).resolve().parents[2] / "common" / "assets" / "robot.xml"
_PACKAGES = ("tandem", "eclipse-zenoh", "mujoco", "pin", "piqp", "rerun-sdk", "mcap", "msgspec")


def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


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
    return parser


SAMPLE_QUEUE = 1 << 16
"""Samples zenoh holds for the writer thread (:meth:`common.bus.Bus.fifo`)."""
IDLE_POLL_S = 0.005
"""How long the writer sleeps when nothing is queued, s."""


class Recorder:
    """Bus → queue → MCAP (+ Rerun). Construct, :meth:`start`, then :meth:`close`."""

    def __init__(self, svc: Service, args: argparse.Namespace, scenario_text: bytes) -> None:
        self.svc = svc
        self.path = new_run_path(args.out, args.prefix)
        attachments = {"scenario.toml": ("application/toml", scenario_text)}
        if ROBOT_MODEL.exists():
            attachments["robot.xml"] = ("application/xml", ROBOT_MODEL.read_bytes())
        self.writer = RunWriter(
            self.path,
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
        )
        target = RerunTarget.parse(args.rerun, args.grpc_port, args.web_port)
        rec = open_stream(target, recording_id=self.path.stem)
        self.rerun = RerunWorker(rec, svc.keys, svc.log, svc.scenario) if rec else None
        self._queue: queue.SimpleQueue[tuple[str, bytes, int] | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._drain, name="mcap-writer", daemon=True)

    def start(self) -> None:
        self._sub = self.svc.bus.fifo(self.svc.keys.everything, SAMPLE_QUEUE)
        self._thread.start()
        self._alive = self.svc.bus.watch_liveliness(self.svc.keys.alive_all, self._on_alive)
        self.svc.log.info("recording", file=str(self.path))

    def _on_alive(self, key: str, alive: bool) -> None:
        self._queue.put((key, json.dumps({"alive": alive}).encode(), time.time_ns()))

    def _drain(self) -> None:
        idle = min(IDLE_POLL_S, self.writer.flush_interval_s / 4)
        while True:
            sample = self._sub.try_recv()
            if sample is not None:
                self._record(str(sample.key_expr), sample.payload.to_bytes(), time.time_ns())
                continue
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                self.writer.maybe_flush()
                time.sleep(idle)
                continue
            if item is None:  # stopping: what zenoh still holds is written, then done
                while (sample := self._sub.try_recv()) is not None:
                    self._record(str(sample.key_expr), sample.payload.to_bytes(), time.time_ns())
                return
            self._record(*item)

    def _record(self, key: str, payload: bytes, t_ns: int) -> None:
        self.writer.write(key, payload, t_ns)
        self.svc.counters["recorded"] += 1
        if self.rerun is not None:
            self.rerun.submit(key, payload)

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
        self.writer.close()
        lost = self.writer.loss.total_lost
        self.svc.log.info("run written", file=str(self.path), messages=self.writer.count, lost=lost)
        for name, count in sorted(self.writer.loss.lost.items()):
            if count:
                self.svc.log.warning("messages lost", publisher=name, lost=count)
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
            svc.counters["lost"] = recorder.writer.loss.total_lost
        recorder.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(build_parser().parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
