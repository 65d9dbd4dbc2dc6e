"""Read a recorded run back, including one whose recorder was killed (no summary, cut chunk).

The records are streamed in file order with :class:`mcap.stream_reader.StreamReader`, so a
missing summary is no obstacle; a truncated last record ends the stream quietly and
:attr:`RunContents.truncated` says so. A run written as segments is read whole from the path
of any of its segments (:func:`services.recorder.segments.segments_of`).
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from services.recorder.segments import segments_of


@dataclass(frozen=True)
class RecordedMessage:
    key: str
    payload: bytes
    log_time_ns: int
    publish_time_ns: int
    schema: str
    """``tandem.<Type>`` or ``""``."""


@dataclass
class RunContents:
    """What a pass over the file found besides the messages."""

    attachments: dict[str, bytes] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    schemas: dict[str, bytes] = field(default_factory=dict)
    truncated: bool = False
    """A file ends without a footer (its writer was killed)."""
    files: list[Path] = field(default_factory=list)
    """The files read, in order (the segments of a split run)."""


def iter_run(path: Path, contents: RunContents | None = None) -> Iterator[RecordedMessage]:
    """The run's messages in file order (every segment); fills ``contents`` as it goes.

    Metadata of a later segment replaces an earlier one's of the same name.
    """
    contents = contents if contents is not None else RunContents()
    for file in segments_of(path):
        yield from iter_file(file, contents)


def iter_file(path: Path, contents: RunContents | None = None) -> Iterator[RecordedMessage]:
    """Messages of one file in file order; fills ``contents`` (attachments, metadata)."""
    contents = contents if contents is not None else RunContents()
    contents.files.append(path)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    footer_seen = False
    with open(path, "rb") as f:
        reader = StreamReader(f, validate_crcs=False)
        records = reader.records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except (McapError, EOFError, struct.error, ValueError) as exc:
                # A chunk cut by a kill: what came before it is intact.
                del exc
                break
            if isinstance(record, Schema):
                schemas[record.id] = record
                contents.schemas[record.name] = record.data
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels[record.channel_id]
                schema = schemas.get(channel.schema_id)
                yield RecordedMessage(
                    key=channel.topic,
                    payload=record.data,
                    log_time_ns=record.log_time,
                    publish_time_ns=record.publish_time,
                    schema=schema.name if schema else "",
                )
            elif isinstance(record, Attachment):
                contents.attachments[record.name] = record.data
            elif isinstance(record, Metadata):
                contents.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Footer):
                footer_seen = True
    contents.truncated = contents.truncated or not footer_seen


def read_run(path: Path) -> tuple[list[RecordedMessage], RunContents]:
    """All messages and the rest of the file at once."""
    contents = RunContents()
    messages = list(iter_run(path, contents))
    return messages, contents


def recover(path: Path, out: Path) -> int:
    """Rewrite a killed recorder's file as a complete MCAP (summary, index); returns messages.

    One file (a segment of a split run on its own). Channels, schemas, attachments and
    metadata are carried over as they were; what follows the last whole record is dropped.
    """
    from mcap.writer import CompressionType, Writer

    contents = RunContents()
    count = 0
    with open(out, "xb") as f:
        writer = Writer(f, compression=CompressionType.ZSTD)
        writer.start(profile="", library="tandem-recorder (recovered)")
        schema_ids: dict[str, int] = {}
        channel_ids: dict[str, int] = {}
        for msg in iter_file(path, contents):
            if msg.schema and msg.schema not in schema_ids:
                schema_ids[msg.schema] = writer.register_schema(
                    msg.schema, "jsonschema", contents.schemas[msg.schema]
                )
            if msg.key not in channel_ids:
                channel_ids[msg.key] = writer.register_channel(
                    msg.key, "json", schema_ids.get(msg.schema, 0)
                )
            writer.add_message(
                channel_ids[msg.key], msg.log_time_ns, msg.payload, msg.publish_time_ns, count
            )
            count += 1
        for name, data in contents.attachments.items():
            writer.add_attachment(0, 0, name, "application/octet-stream", data)
        for name, metadata in contents.metadata.items():
            writer.add_metadata(name, metadata)
        writer.add_metadata("recovery", {"source": str(path), "truncated": str(contents.truncated)})
        writer.finish()
    return count
