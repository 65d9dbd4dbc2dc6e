"""One MCAP file per run: channels per key, JSON Schema per message type, periodic flush.

Plain file I/O, no bus: :class:`RunWriter` takes ``(key, payload, log_time_ns)`` records.

Layout (the Foxglove convention, so Foxglove Studio and the ``mcap`` CLI read it too):

- one *schema* per message type: name ``tandem.<Type>``, encoding ``jsonschema``, data its
  JSON Schema (:func:`common.messages.json_schema`); keys that are not tandem's get no schema;
- one *channel* per key expression, message encoding ``json``;
- ``log_time`` = wall clock at reception, ``publish_time`` = the header's sim time (ns) when
  the message has one, else ``log_time``;
- attachments: the scenario and the robot model; metadata ``tandem`` (versions, command
  line) at start and ``loss`` (messages lost per publisher) at a clean close;
- zstd chunks, and :meth:`RunWriter.maybe_flush` closes the open chunk at least every
  ``flush_interval_s`` so a killed recorder loses at most about that much.
"""

from __future__ import annotations

import datetime as dt
import json
import time
from pathlib import Path
from typing import BinaryIO

import msgspec
from mcap.writer import CompressionType, Writer

from common import messages as m
from common.keys import Keys


class _Stamped(msgspec.Struct):
    """Just enough of any message to count losses (other fields are ignored)."""

    header: m.Header | None = None


_STAMPED = msgspec.json.Decoder(_Stamped)


class LossCounter:
    """Messages lost per publisher, from the headers' sequence numbers.

    A publisher is ``(key, sender)``. A gap in ``seq`` counts as lost; a lower ``seq`` than
    expected means the publisher restarted, which is counted, not lost.
    """

    def __init__(self) -> None:
        self._next: dict[tuple[str, str], int] = {}
        self.lost: dict[str, int] = {}
        self.received: dict[str, int] = {}
        self.restarts: dict[str, int] = {}

    def observe(self, key: str, sender: str, seq: int) -> None:
        name = f"{key}#{sender}"
        expected = self._next.get((key, sender))
        self.received[name] = self.received.get(name, 0) + 1
        if expected is not None:
            if seq > expected:
                self.lost[name] = self.lost.get(name, 0) + seq - expected
            elif seq < expected:
                self.restarts[name] = self.restarts.get(name, 0) + 1
        self.lost.setdefault(name, 0)
        self._next[(key, sender)] = seq + 1

    @property
    def total_lost(self) -> int:
        return sum(self.lost.values())


def new_run_path(out_dir: Path, prefix: str = "run") -> Path:
    """A file name no earlier run has: ``run-YYYYmmdd-HHMMSS[-n].mcap``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    path = out_dir / f"{prefix}-{stamp}.mcap"
    n = 1
    while path.exists():
        path = out_dir / f"{prefix}-{stamp}-{n}.mcap"
        n += 1
    return path


class RunWriter:
    """Writes one run; never overwrites (the file is opened exclusively)."""

    def __init__(
        self,
        path: Path,
        keys: Keys,
        *,
        metadata: dict[str, str] | None = None,
        attachments: dict[str, tuple[str, bytes]] | None = None,
        flush_interval_s: float = 0.5,
        chunk_size: int = 1 << 20,
    ) -> None:
        self.path = path
        self.keys = keys
        self._file: BinaryIO = open(path, "xb")  # noqa: SIM115 — closed in close()
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="tandem-recorder")
        self._schemas: dict[type, int] = {}
        self._channels: dict[str, int] = {}
        self.loss = LossCounter()
        self.count = 0
        self.flush_interval_s = flush_interval_s
        self._last_flush = time.monotonic()
        self._closed = False
        if metadata:
            self._writer.add_metadata("tandem", metadata)
        now = time.time_ns()
        for name, (media_type, data) in (attachments or {}).items():
            self._writer.add_attachment(
                create_time=now, log_time=now, name=name, media_type=media_type, data=data
            )
        self._writer.flush()

    def _channel(self, key: str) -> int:
        channel = self._channels.get(key)
        if channel is not None:
            return channel
        kind = self.keys.message_type(key)
        schema_id = 0
        if kind is not None:
            schema_id = self._schemas.get(kind, 0)
            if not schema_id:
                schema_id = self._writer.register_schema(
                    name=f"tandem.{kind.__name__}",
                    encoding="jsonschema",
                    data=json.dumps(m.json_schema(kind)).encode(),
                )
                self._schemas[kind] = schema_id
        channel = self._writer.register_channel(
            topic=key, message_encoding="json", schema_id=schema_id
        )
        self._channels[key] = channel
        return channel

    def write(self, key: str, payload: bytes, log_time_ns: int) -> None:
        """Record one message; count losses from its header if it has one."""
        publish_time = log_time_ns
        try:
            stamped = _STAMPED.decode(payload)
        except (msgspec.DecodeError, msgspec.ValidationError):
            stamped = None  # not ours or malformed: recorded as it came
        if stamped is not None and stamped.header is not None:
            h = stamped.header
            self.loss.observe(key, h.sender, h.seq)
            publish_time = int(h.stamp * 1e9)
        self._writer.add_message(
            channel_id=self._channel(key),
            log_time=log_time_ns,
            publish_time=publish_time,
            data=payload,
            sequence=self.count & 0xFFFFFFFF,
        )
        self.count += 1
        self.maybe_flush()

    def maybe_flush(self) -> None:
        if time.monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def flush(self) -> None:
        """Close the open chunk and hand it to the OS (survives a kill -9 of this process)."""
        self._writer.flush()
        self._last_flush = time.monotonic()

    def close(self) -> None:
        """Write the loss counts and the summary; the file is complete after this."""
        if self._closed:
            return
        self._closed = True
        self._writer.add_metadata(
            "loss",
            {
                "total_lost": str(self.loss.total_lost),
                "messages": str(self.count),
                **{f"lost:{k}": str(v) for k, v in sorted(self.loss.lost.items())},
            },
        )
        self._writer.finish()
        self._file.close()
