"""A fast pass over an MCAP file's records, in file order, that stops quietly at a cut.

The ``mcap`` package's :class:`~mcap.stream_reader.StreamReader` builds an object per record
(some 40 µs a message); a replay of a long run reads hundreds of thousands. This pass reads
the records tandem's reader needs (schemas, channels, messages, attachments, metadata, the
footer) straight from the bytes with :func:`struct.unpack_from`, decompresses each chunk
once, and skips the rest (indexes, statistics). It reads any MCAP whose chunks are
uncompressed, zstd or lz4 (the format: https://mcap.dev/spec).

A file whose writer was killed ends in a cut record, or a chunk that does not decompress:
the pass ends before it, and :attr:`Scan.complete` stays False (no footer seen).
"""

from __future__ import annotations

import mmap
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import zstandard

MAGIC = b"\x89MCAP0\r\n"
OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x02, 0x03, 0x04, 0x05, 0x06
OP_ATTACHMENT, OP_METADATA = 0x09, 0x0C
_RECORD = struct.Struct("<BQ")
_MESSAGE = struct.Struct("<HIQQ")
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_CHUNK = struct.Struct("<QQQI")


@dataclass(frozen=True)
class SchemaRecord:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class ChannelRecord:
    id: int
    schema_id: int
    topic: str
    message_encoding: str


@dataclass
class Scan:
    """What the pass found besides the messages (filled as it goes)."""

    schemas: dict[int, SchemaRecord]
    channels: dict[int, ChannelRecord]
    attachments: dict[str, bytes]
    metadata: dict[str, dict[str, str]]
    complete: bool = False
    """The footer was reached (the file is whole)."""


Message = tuple[int, int, int, bytes]
"""``(channel_id, log_time_ns, publish_time_ns, data)``."""


def _string(buf: bytes | memoryview, at: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, at)
    at += 4
    return bytes(buf[at : at + n]).decode(), at + n


def _decompress(compression: str, data: bytes | memoryview, size: int) -> bytes:
    if compression == "":
        return bytes(data)
    if compression == "zstd":
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame  # only for foreign files: tandem writes zstd

        return lz4.frame.decompress(bytes(data))
    raise ValueError(f"unknown chunk compression {compression!r}")


class _Cut(Exception):
    """The bytes end inside a record."""


def _records(
    buf: bytes | memoryview, scan: Scan, wanted: Callable[[int], bool]
) -> Iterator[Message]:
    at, end = 0, len(buf)
    while at < end:
        if at + 9 > end:
            raise _Cut
        op, length = _RECORD.unpack_from(buf, at)
        body = at + 9
        at = body + length
        if at > end:
            raise _Cut
        if op == OP_MESSAGE:
            channel, _seq, log_time, publish_time = _MESSAGE.unpack_from(buf, body)
            if wanted(channel):
                yield channel, log_time, publish_time, bytes(buf[body + 22 : at])
        elif op == OP_CHUNK:
            _start, _end, size, _crc = _CHUNK.unpack_from(buf, body)
            compression, p = _string(buf, body + 28)
            (n,) = _U64.unpack_from(buf, p)
            try:
                inner = _decompress(compression, buf[p + 8 : p + 8 + n], size)
            except (zstandard.ZstdError, ValueError) as exc:
                raise _Cut from exc
            yield from _records(inner, scan, wanted)
        elif op == OP_SCHEMA:
            (ident,) = _U16.unpack_from(buf, body)
            name, p = _string(buf, body + 2)
            encoding, p = _string(buf, p)
            (n,) = _U32.unpack_from(buf, p)
            scan.schemas[ident] = SchemaRecord(ident, name, encoding, bytes(buf[p + 4 : p + 4 + n]))
        elif op == OP_CHANNEL:
            ident, schema_id = struct.unpack_from("<HH", buf, body)
            topic, p = _string(buf, body + 4)
            encoding, p = _string(buf, p)
            scan.channels[ident] = ChannelRecord(ident, schema_id, topic, encoding)
        elif op == OP_ATTACHMENT:
            name, p = _string(buf, body + 16)
            _media, p = _string(buf, p)
            (n,) = _U64.unpack_from(buf, p)
            scan.attachments[name] = bytes(buf[p + 8 : p + 8 + n])
        elif op == OP_METADATA:
            name, p = _string(buf, body)
            (n,) = _U32.unpack_from(buf, p)
            p += 4
            stop, entries = p + n, {}
            while p < stop:
                key, p = _string(buf, p)
                entries[key], p = _string(buf, p)
            scan.metadata[name] = entries
        elif op == OP_FOOTER:
            scan.complete = True
            return  # only the closing magic bytes follow


def scan_file(
    path: Path, scan: Scan, wanted: Callable[[int], bool] = lambda _channel: True
) -> Iterator[Message]:
    """Every message of ``path`` whose channel id is ``wanted``, in file order; fills ``scan``.

    ``wanted`` is asked once per message, after the file's channel records (which precede
    their messages) are in ``scan.channels``.
    """
    with open(path, "rb") as f:
        size = f.seek(0, 2)
        if size < len(MAGIC):
            return
        with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            view = memoryview(mm)
            try:
                if bytes(view[: len(MAGIC)]) != MAGIC:
                    raise ValueError(f"{path}: not an MCAP file")
                try:
                    # after the footer come only the closing magic bytes
                    yield from _records(view[len(MAGIC) : size], scan, wanted)
                except (_Cut, struct.error, UnicodeDecodeError):
                    return
            finally:
                view.release()
