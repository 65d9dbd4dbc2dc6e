"""Rerun output for the recorder and the replay: where the stream goes, and a worker that logs.

Modes (``--rerun``): ``spawn`` a viewer, ``connect URL`` to a running one, ``serve`` the gRPC
server and the bundled web viewer, ``save FILE`` to an ``.rrd``, ``none``.
"""

from __future__ import annotations

import queue
import threading
from dataclasses import dataclass

import rerun as rr

from common import config as cfg
from common import messages as m
from common.errors import Rejected
from common.keys import Keys
from common.logs import Logger
from services.recorder.rerun_mapping import RerunMapper, blueprint

DEFAULT_GRPC_PORT = 9876
DEFAULT_WEB_PORT = 9090


@dataclass(frozen=True)
class RerunTarget:
    mode: str = "none"
    """``spawn``, ``connect``, ``serve``, ``save`` or ``none``."""
    arg: str | None = None
    """The URL for ``connect``, the file for ``save``."""
    grpc_port: int = DEFAULT_GRPC_PORT
    web_port: int = DEFAULT_WEB_PORT

    @classmethod
    def parse(cls, words: list[str], grpc_port: int, web_port: int) -> RerunTarget:
        mode, *rest = words or ["none"]
        if mode not in ("spawn", "connect", "serve", "save", "none"):
            raise Rejected(f"--rerun: unknown mode {mode!r}")
        if mode in ("connect", "save") and len(rest) != 1:
            raise Rejected(f"--rerun {mode} needs one argument (URL or FILE)")
        if mode not in ("connect", "save") and rest:
            raise Rejected(f"--rerun {mode} takes no argument")
        return cls(mode, rest[0] if rest else None, grpc_port, web_port)


def open_stream(target: RerunTarget, recording_id: str | None = None) -> rr.RecordingStream | None:
    """A recording stream sending where ``target`` says, with tandem's blueprint."""
    if target.mode == "none":
        return None
    rec = rr.RecordingStream("tandem", recording_id=recording_id)
    bp = blueprint()
    if target.mode == "spawn":
        rec.spawn(default_blueprint=bp)
    elif target.mode == "connect":
        rec.connect_grpc(target.arg, default_blueprint=bp)
    elif target.mode == "save":
        rec.save(target.arg, default_blueprint=bp)
    elif target.mode == "serve":
        url = rec.serve_grpc(grpc_port=target.grpc_port, default_blueprint=bp)
        rr.serve_web_viewer(web_port=target.web_port, open_browser=False, connect_to=url)
    return rec


class RerunWorker:
    """Decodes and logs messages on its own thread, so Rerun never slows the MCAP writer."""

    def __init__(
        self, rec: rr.RecordingStream, keys: Keys, log: Logger, scenario: cfg.Scenario | None
    ) -> None:
        self.rec = rec
        self.mapper = RerunMapper(rec, keys)
        self.keys = keys
        self.log = log
        self.logged = 0
        self.skipped = 0
        self._queue: queue.Queue[tuple[str, bytes] | None] = queue.Queue(maxsize=20_000)
        if scenario is not None:
            self.mapper.log_scenario(scenario)
        self._thread = threading.Thread(target=self._run, name="rerun", daemon=True)
        self._thread.start()

    def submit(self, key: str, payload: bytes) -> None:
        try:
            self._queue.put_nowait((key, payload))
        except queue.Full:
            self.skipped += 1  # the viewer falls behind; the MCAP still has everything

    def log_now(self, key: str, payload: bytes) -> None:
        """Log on the caller's thread (replay, where order and completeness matter)."""
        kind = self.keys.message_type(key)
        if kind is None:
            return
        try:
            msg = m.decode(payload, kind)
        except m.DecodeError:
            self.skipped += 1
            return
        self.mapper.log(key, msg)
        self.logged += 1

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            try:
                self.log_now(*item)
            except Exception as exc:  # a viewer problem must not stop the recording
                self.log.warning("rerun logging failed", reason=repr(exc))

    def close(self) -> None:
        self._queue.put(None)
        self._thread.join(timeout=10.0)
        self.rec.flush()
