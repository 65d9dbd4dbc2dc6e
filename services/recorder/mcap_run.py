"""One run as MCAP: channels per key, JSON Schema per message type, periodic flush, segments.

Plain file I/O, no bus: :class:`RunWriter` takes ``(key, payload, log_time_ns, source,
seq)`` records.

Layout (the Foxglove convention, so Foxglove Studio and the ``mcap`` CLI read it too):

- one *schema* per message type: name ``tandem.<Type>``, encoding ``jsonschema``, data its
  JSON Schema (:func:`common.messages.json_schema`); keys that are not tandem's get no schema;
- one *channel* per key expression, message encoding ``json``;
- ``log_time`` = run time (the header's sim time, kept going forward across simulator
  resets: :mod:`services.recorder.timeline`), so viewers' default timeline is sim time;
  ``publish_time`` = the wall clock at reception;
- extra channels derived from the JSON ones (:mod:`services.recorder.extra`: Foxglove
  protobuf, ROS 2 CDR) on the same times; a failure to derive one is counted
  (``extra_errors:<name>``), never raised;
- attachments: the scenario and the robot model; metadata ``tandem`` (versions, command
  line) at start and ``loss`` (:meth:`services.recorder.loss.LossCounter.metadata`) at the
  close of each file;
- zstd chunks, and :meth:`RunWriter.maybe_flush` closes the open chunk at least every
  ``flush_interval_s`` so a killed recorder loses at most about that much.

The recorder never needs a payload to decode: the sequence number comes with the sample
(zenoh source info), and a payload whose header cannot be read (malformed, nested too deep,
over :data:`HEADER_READ_LIMIT`) is stored as it came, counted as ``unreadable:<key>``.

With ``split_s`` and/or ``split_bytes`` the run is written as segments
(:mod:`services.recorder.segments`): each is a complete MCAP (schemas, channels, metadata
and attachments of its own, summary at its close), so a crash costs at most the open one.
The ``loss`` of a segment counts the whole run so far, ``final`` says whether it is the last.
"""

from __future__ import annotations

import contextlib
import json
import time
from pathlib import Path
from typing import BinaryIO

import msgspec
from mcap.writer import CompressionType, Writer

from common import messages as m
from common.keys import Keys
from services.recorder.extra import Derived, ExtraChannels
from services.recorder.loss import LossCounter
from services.recorder.segments import segment_path
from services.recorder.timeline import RunClock

HEADER_READ_LIMIT = 1 << 20
"""Largest payload whose header is read for ``publish_time``, bytes."""


class _Stamped(msgspec.Struct):
    """Just enough of any message to stamp it (other fields are ignored)."""

    header: m.Header | None = None


_STAMPED = msgspec.json.Decoder(_Stamped)


def header_stamp_ns(payload: bytes) -> int | None:
    """The header's sim time in ns, or None when the payload has no readable header."""
    if len(payload) > HEADER_READ_LIMIT:
        return None
    try:
        stamped = _STAMPED.decode(payload)
    except Exception:  # malformed, foreign, or nested past msgspec's recursion limit
        return None
    return None if stamped.header is None else round(stamped.header.stamp * 1e9)


class RunWriter:
    """Writes one run; never overwrites (each file is opened exclusively).

    ``run`` is the run's stem: the file is ``<run>.mcap``, or ``<run>_000.mcap``… when
    ``split_s`` (wall seconds per segment) or ``split_bytes`` (bytes per segment) is set.
    """

    def __init__(
        self,
        run: Path,
        keys: Keys,
        *,
        metadata: dict[str, str] | None = None,
        attachments: dict[str, tuple[str, bytes]] | None = None,
        flush_interval_s: float = 0.5,
        chunk_size: int = 1 << 20,
        split_s: float | None = None,
        split_bytes: int | None = None,
        extras: tuple[ExtraChannels, ...] = (),
    ) -> None:
        self.run = run
        self.extras = extras
        self._extra_kinds = frozenset().union(*(e.kinds for e in extras)) if extras else frozenset()
        self.extra_errors: dict[str, int] = {}
        """Messages per extra set that could not be derived (the JSON ones are written)."""
        self.extra_count: dict[str, int] = {}
        """Messages written per extra set."""
        self.clock = RunClock()
        self.keys = keys
        self.metadata = metadata or {}
        self.attachments = attachments or {}
        self.chunk_size = chunk_size
        self.split_s = split_s
        self.split_bytes = split_bytes
        self.segmented = bool(split_s or split_bytes)
        self.paths: list[Path] = []
        self.loss = LossCounter()
        self.unreadable: dict[str, int] = {}
        """Messages per key stored without a readable header."""
        self.count = 0
        self.flush_interval_s = flush_interval_s
        self._closed = False
        self._open(0)

    @property
    def path(self) -> Path:
        """The run's first file (names the whole run: :func:`segments.segments_of`)."""
        return self.paths[0]

    def _open(self, index: int) -> None:
        path = segment_path(self.run, index) if self.segmented else self.run.with_suffix(".mcap")
        self._file: BinaryIO = open(path, "xb")  # noqa: SIM115 — closed in _finish()
        self.paths.append(path)
        self._writer = Writer(
            self._file, chunk_size=self.chunk_size, compression=CompressionType.ZSTD
        )
        self._writer.start(profile="", library="tandem-recorder")
        self._schemas: dict[type, int] = {}
        self._channels: dict[str, int] = {}
        self._extra_schemas: dict[tuple[str, str], int] = {}
        self._extra_channels: dict[tuple[str, str], int] = {}
        for extra in self.extras:
            extra.on_file()
        self._opened_at = time.monotonic()
        self._last_flush = self._opened_at
        if self.metadata:
            self._writer.add_metadata("tandem", self.metadata)
        if self.segmented:
            self._writer.add_metadata("segment", {"index": str(index), "run": self.run.name})
        now = time.time_ns()
        for name, (media_type, data) in self.attachments.items():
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

    def write(
        self,
        key: str,
        payload: bytes,
        wall_time_ns: int,
        source: str | None = None,
        seq: int | None = None,
        *,
        own: bool = False,
    ) -> None:
        """Record one message received at ``wall_time_ns`` (the wall clock, ns);
        ``source``/``seq`` (zenoh source info) count the losses.

        ``own``: a record the recorder makes itself (liveliness), not a sample to check.
        """
        if self._split_due():
            self._roll()
        if not own:
            self.loss.observe(key, source, seq)
        kind = self.keys.message_type(key)
        msg = self._decoded(kind, payload) if kind in self._extra_kinds else None
        stamp = header_stamp_ns(payload) if msg is None else round(msg.header.stamp * 1e9)
        if stamp is None and kind is not None:
            self.unreadable[key] = self.unreadable.get(key, 0) + 1
        if kind is m.Clock and stamp is not None:
            log_time = self.clock.on_clock(stamp)
        else:
            log_time = self.clock.at(stamp)
        self._writer.add_message(
            channel_id=self._channel(key),
            log_time=log_time,
            publish_time=wall_time_ns,
            data=payload,
            sequence=self.count & 0xFFFFFFFF,
        )
        self.count += 1
        if msg is not None:
            self._write_extras(key, kind, msg, log_time, wall_time_ns)
        self.maybe_flush()

    @staticmethod
    def _decoded(kind: type[m.Message], payload: bytes) -> m.Message | None:
        """The message an extra channel reads (None: invalid, or without a header; the JSON
        channel has it as it came)."""
        if len(payload) > HEADER_READ_LIMIT:
            return None
        try:
            msg = m.decode(payload, kind)
        except m.DecodeError:
            return None
        return msg if getattr(msg, "header", None) is not None else None

    def _write_extras(
        self, key: str, kind: type[m.Message], msg: m.Message, log_time: int, wall_time: int
    ) -> None:
        """The extra channels' messages for one JSON message (already written)."""
        for extra in self.extras:
            if kind not in extra.kinds:
                continue
            try:
                derived = list(extra.derive(key, msg, log_time))
            except Exception:  # a view must never cost the record
                self.extra_errors[extra.name] = self.extra_errors.get(extra.name, 0) + 1
                continue
            for d in derived:
                self._write_derived(extra, d, log_time, wall_time)

    def _write_derived(self, extra: ExtraChannels, d: Derived, log_time: int, wall: int) -> None:
        channel = self._extra_channels.get((extra.name, d.topic))
        if channel is None:
            schema_id = self._extra_schemas.get((extra.name, d.schema))
            if schema_id is None:
                try:
                    data = extra.schema(d.schema)
                except Exception:  # a view's schema must never cost the record either
                    self.extra_errors[extra.name] = self.extra_errors.get(extra.name, 0) + 1
                    return
                schema_id = self._writer.register_schema(
                    name=d.schema, encoding=extra.schema_encoding, data=data
                )
                self._extra_schemas[(extra.name, d.schema)] = schema_id
            channel = self._writer.register_channel(
                topic=d.topic, message_encoding=extra.message_encoding, schema_id=schema_id
            )
            self._extra_channels[(extra.name, d.topic)] = channel
        self._writer.add_message(
            channel_id=channel,
            log_time=log_time if d.log_time_ns is None else d.log_time_ns,
            publish_time=wall,
            data=d.data,
            sequence=self.count & 0xFFFFFFFF,
        )
        self.extra_count[extra.name] = self.extra_count.get(extra.name, 0) + 1

    def _split_due(self) -> bool:
        if self.split_s and time.monotonic() - self._opened_at >= self.split_s:
            return True
        return bool(self.split_bytes and self._file.tell() >= self.split_bytes)

    def _roll(self) -> None:
        """Finish the open segment (readable from now on) and open the next."""
        self._finish(final=False)
        self._open(len(self.paths))

    def maybe_flush(self) -> None:
        if self.segmented and self._split_due():
            self._roll()
        elif time.monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def flush(self) -> None:
        """Close the open chunk and hand it to the OS (survives a kill -9 of this process)."""
        self._writer.flush()
        self._last_flush = time.monotonic()

    def _finish(self, final: bool) -> None:
        self._writer.add_metadata(
            "loss",
            {
                **self.loss.metadata(),
                "messages": str(self.count),
                "final": str(final).lower(),
                **{f"unreadable:{k}": str(v) for k, v in sorted(self.unreadable.items())},
                **{f"extra_messages:{k}": str(v) for k, v in sorted(self.extra_count.items())},
                **{f"extra_errors:{k}": str(v) for k, v in sorted(self.extra_errors.items())},
                "resets": str(self.clock.resets),
            },
        )
        self._writer.finish()
        self._file.close()

    def close(self) -> None:
        """Write the loss counts and the summary; the run is complete after this."""
        if self._closed:
            return
        self._closed = True
        self._finish(final=True)

    def abandon(self) -> None:
        """Close the open file as it stands (after a write failed: no summary is attempted)."""
        self._closed = True
        with contextlib.suppress(OSError):  # what the OS has is what the file holds
            self._file.close()
