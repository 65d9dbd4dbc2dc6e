"""Read a recorded run back, including one whose recorder was killed (no summary, cut chunk).

The records are read in file order (:mod:`services.recorder.mcap_scan`), so a missing
summary is no obstacle; a truncated last record ends the pass quietly and
:attr:`RunContents.truncated` says so. A run written as segments is read whole from the path
of any of its segments (:func:`services.recorder.segments.segments_of`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from services.recorder.mcap_scan import Scan, scan_file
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
    encodings: dict[str, str] = field(default_factory=dict)
    """Each topic's message encoding (``json``, ``protobuf``, ``cdr``)."""
    schema_encodings: dict[str, str] = field(default_factory=dict)
    """Each schema's encoding (``jsonschema``, ``protobuf``, ``ros2msg``)."""


def iter_run(
    path: Path, contents: RunContents | None = None, topics: Callable[[str], bool] | None = None
) -> Iterator[RecordedMessage]:
    """The run's messages in file order (every segment); fills ``contents`` as it goes.

    Metadata of a later segment replaces an earlier one's of the same name. ``topics``: only
    the channels whose topic it accepts.
    """
    contents = contents if contents is not None else RunContents()
    for file in segments_of(path):
        yield from iter_file(file, contents, topics)


def iter_file(
    path: Path, contents: RunContents | None = None, topics: Callable[[str], bool] | None = None
) -> Iterator[RecordedMessage]:
    """Messages of one file in file order; fills ``contents`` (attachments, metadata).

    ``topics``: only the messages of channels whose topic it accepts (all by default).
    """
    contents = contents if contents is not None else RunContents()
    contents.files.append(path)
    scan = Scan({}, {}, contents.attachments, contents.metadata)
    wanted: dict[int, bool] = {}

    def take(channel: int) -> bool:
        ok = wanted.get(channel)
        if ok is None:
            ok = wanted[channel] = topics is None or topics(scan.channels[channel].topic)
        return ok

    topic_of: dict[int, tuple[str, str]] = {}
    for channel, log_time, publish_time, data in scan_file(path, scan, take):
        named = topic_of.get(channel)
        if named is None:
            record = scan.channels[channel]
            schema = scan.schemas.get(record.schema_id)
            named = topic_of[channel] = (record.topic, schema.name if schema else "")
            contents.encodings[record.topic] = record.message_encoding
            if schema is not None:
                contents.schemas[schema.name] = schema.data
                contents.schema_encodings[schema.name] = schema.encoding
        yield RecordedMessage(named[0], data, log_time, publish_time, named[1])
    contents.truncated = contents.truncated or not scan.complete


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
                    msg.schema, contents.schema_encodings[msg.schema], contents.schemas[msg.schema]
                )
            if msg.key not in channel_ids:
                channel_ids[msg.key] = writer.register_channel(
                    msg.key, contents.encodings[msg.key], schema_ids.get(msg.schema, 0)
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
