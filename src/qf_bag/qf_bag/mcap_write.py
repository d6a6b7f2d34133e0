"""MCAP written record by record: chunks built in memory or copied whole, and the summary.

One writer serves everything in qf_bag that writes MCAP: the recorder's splits and
the producing processes' parts (:mod:`qf_bag.writer`), a rebuilt split
(:mod:`qf_bag.recovery`) and a joined bag (:mod:`qf_bag.join`). What they share is
in :class:`McapOut`: the file's records, the statistics and the summary.

The records (https://mcap.dev/spec), each ``opcode (u8) | length (u64, LE) | body``:
after the magic and the Header (profile, library), the Schemas and Channels, then
the messages grouped in Chunks; each Chunk (start and end log time [ns], the size
and CRC-32 of its uncompressed records, the compression, the compressed records)
is followed by one Message Index per channel in it (``(log time, offset in the
uncompressed records)`` per message). Then Data End, the summary (the Schemas and
Channels again, Statistics, one Chunk Index per chunk with its offset in the file
and its message indexes', the Metadata and Attachment indexes), one Summary
Offset per group of the summary, the Footer (where the summary and its offsets
start, the summary's CRC) and the magic again.

Two choices differ from the ``mcap`` library's ``Writer``, for qf's uses:

* Ids are the caller's. The library numbers schemas and channels 1, 2, ... in each
  file, so the files of one run clash; a run's writers each take their own ids
  (:mod:`qf_bag.splits`), and :mod:`qf_bag.join` copies their chunks into one file
  unchanged because no two mean different channels by one id.
* Schemas and Channels are written at top level, before the first chunk that uses
  them, never inside a chunk. A joined file orders chunks by time across files,
  so a reader that walks the file front to back (``mcap_scan``) still meets every
  channel before its messages.

And it is cheaper per message (about 1 µs against 5.6 µs, ``add_message`` of the
library's writer): a message is packed with one ``struct`` call into the chunk's
buffer, and its index entry appended to an ``array``.
"""

from __future__ import annotations

import struct
import sys
import zlib
from array import array
from collections.abc import Mapping
from dataclasses import dataclass
from typing import BinaryIO

import lz4.frame
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

from .errors import BagError

MAGIC = b"\x89MCAP0\r\n"
"""First and last bytes of an MCAP file."""
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
OP_CHUNK, OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT = 0x06, 0x07, 0x08, 0x09
OP_ATTACHMENT_INDEX, OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX = 0x0A, 0x0B, 0x0C, 0x0D
OP_SUMMARY_OFFSET, OP_DATA_END = 0x0E, 0x0F
RECORD_HEADER = 9
"""Bytes before a record's body: opcode (u8) and length (u64)."""
MESSAGE_FIXED = 22
"""Bytes of a Message body before its data: channel id, sequence, log and publish time."""
COMPRESSIONS = ("", "zstd", "lz4")
"""Chunk compressions by their MCAP name; ``""`` is none."""

_RECORD = struct.Struct("<BQ")
_MESSAGE = struct.Struct("<BQHIQQ")  # record header, channel id, sequence, log, publish time
_CHUNK_FIXED = struct.Struct("<QQQI")  # start, end, uncompressed size, uncompressed CRC
_INDEX_FIXED = struct.Struct("<HI")  # channel id, byte length of the entries
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_FOOTER_PREFIX = struct.Struct("<BQQQ")  # opcode, length, summary start, summary offsets start
_FOOTER_BODY = 8 + 8 + 4
_LITTLE_ENDIAN = sys.byteorder == "little"


class ChunkError(BagError, ValueError):
    """A chunk's records do not decode: unknown compression or damaged bytes."""


class McapWriteError(BagError, ValueError):
    """A record the writer refuses: an id taken by a different schema or channel."""


# --------------------------------------------------------------------------
# Compression
# --------------------------------------------------------------------------

_ZSTD = zstandard.ZstdCompressor()


def compress(compression: str, data: bytes) -> bytes:
    """``data`` compressed as a chunk's records are (``""``: unchanged).

    :raises ChunkError: on a compression not in :data:`COMPRESSIONS`.
    """
    if compression == "zstd":
        return _ZSTD.compress(data)
    if compression == "lz4":
        return bytes(lz4.frame.compress(data))
    if compression == "":
        return data
    raise ChunkError(f"chunk compression: expected one of {list(COMPRESSIONS)}, "
                     f"found {compression!r}")


def decompress(compression: str, data: bytes, size: int) -> bytes:
    """The ``size`` bytes of records that ``data``, compressed with ``compression``, holds.

    :raises ChunkError: on an unknown compression or data that does not decode to
        ``size`` bytes.
    """
    try:
        if compression == "zstd":
            out = bytes(zstandard.ZstdDecompressor().decompress(data, max_output_size=size))
        elif compression == "lz4":
            out = bytes(lz4.frame.decompress(data))
        elif compression == "":
            out = data
        else:
            raise ChunkError(f"unknown chunk compression {compression!r}")
    except (zstandard.ZstdError, RuntimeError) as error:
        raise ChunkError(f"{compression} chunk does not decode: {error}") from error
    if len(out) != size:
        raise ChunkError(f"chunk of {len(out)} bytes, {size} announced")
    return out


# --------------------------------------------------------------------------
# Records
# --------------------------------------------------------------------------

def encode(record: McapRecord) -> bytes:
    """The bytes of one record (opcode, length, body), by the ``mcap`` library's classes."""
    builder = RecordBuilder()
    record.write(builder)
    return bytes(builder.end())


def same_schema(a: Schema, b: Schema) -> bool:
    """Whether two Schema records say the same (a repeated record must)."""
    return (a.id, a.name, a.encoding, bytes(a.data)) == (b.id, b.name, b.encoding, bytes(b.data))


def same_channel(a: Channel, b: Channel) -> bool:
    """Whether two Channel records say the same (a repeated record must)."""
    return ((a.id, a.schema_id, a.topic, a.message_encoding, dict(a.metadata))
            == (b.id, b.schema_id, b.topic, b.message_encoding, dict(b.metadata)))


MessageIndexes = Mapping[int, "array[int]"]
"""channel id -> flat (log time [ns], offset in the uncompressed records) pairs."""


def encode_chunk(records: bytes, indexes: MessageIndexes, start_ns: int, end_ns: int,
                 compression: str) -> tuple[bytes, ChunkIndex]:
    """A Chunk record of ``records`` followed by its Message Index records.

    :param indexes: the messages of ``records`` per channel, in record order.
    :param start_ns: the earliest log time in ``records`` [ns].
    :param end_ns: the latest log time in ``records`` [ns].
    :return: the bytes, and their Chunk Index as if they started at offset 0.
    """
    packed = compress(compression, records)
    name = compression.encode()
    body_length = _CHUNK_FIXED.size + 4 + len(name) + 8 + len(packed)
    head = b"".join((_RECORD.pack(OP_CHUNK, body_length),
                     _CHUNK_FIXED.pack(start_ns, end_ns, len(records), zlib.crc32(records)),
                     _U32.pack(len(name)), name, _U64.pack(len(packed))))
    chunk_length = len(head) + len(packed)
    parts = [head, packed]
    offsets: dict[int, int] = {}
    at = chunk_length
    for channel_id, entries in indexes.items():
        if not _LITTLE_ENDIAN:
            entries = array("Q", entries)
            entries.byteswap()
        data = entries.tobytes()
        record = b"".join((_RECORD.pack(OP_MESSAGE_INDEX, _INDEX_FIXED.size + len(data)),
                           _INDEX_FIXED.pack(channel_id, len(data)), data))
        offsets[channel_id] = at
        at += len(record)
        parts.append(record)
    index = ChunkIndex(
        message_start_time=start_ns, message_end_time=end_ns, chunk_start_offset=0,
        chunk_length=chunk_length, message_index_offsets=offsets,
        message_index_length=at - chunk_length, compression=compression,
        compressed_size=len(packed), uncompressed_size=len(records))
    return b"".join(parts), index


def message_counts(indexes: bytes) -> dict[int, int]:
    """Messages per channel id that the Message Index records in ``indexes`` list.

    :raises McapWriteError: when ``indexes`` holds anything but whole Message Index records.
    """
    counts: dict[int, int] = {}
    at = 0
    while at < len(indexes):
        if at + RECORD_HEADER + _INDEX_FIXED.size > len(indexes):
            raise McapWriteError(f"message index cut at byte {at} of {len(indexes)}")
        opcode, length = _RECORD.unpack_from(indexes, at)
        channel_id, size = _INDEX_FIXED.unpack_from(indexes, at + RECORD_HEADER)
        if opcode != OP_MESSAGE_INDEX or length != _INDEX_FIXED.size + size or size % 16:
            raise McapWriteError(f"byte {at}: expected a message index, found record "
                                 f"0x{opcode:02x} of {length} bytes")
        counts[channel_id] = counts.get(channel_id, 0) + size // 16
        at += RECORD_HEADER + length
    return counts


# --------------------------------------------------------------------------
# A file
# --------------------------------------------------------------------------

@dataclass
class _Chunk:
    """The chunk in progress: its records, their index, their time span [ns]."""

    records: bytearray
    indexes: dict[int, array[int]]
    start_ns: int = 0
    end_ns: int = 0


class McapOut:
    """An MCAP file written to ``stream`` from its current position (the file's start).

    Messages go into the chunk in progress until :meth:`end_chunk`; whole chunks of
    another file are copied with :meth:`copy_chunk`. Nothing is forced to disk here:
    the caller flushes and syncs ``stream`` (see :class:`qf_bag.writer.ChunkPolicy`).
    Not thread-safe: one thread writes.

    :param compression: of the chunks built here, one of :data:`COMPRESSIONS`.
    :raises ChunkError: on an unknown compression.
    """

    def __init__(self, stream: BinaryIO, *, profile: str, library: str,
                 compression: str = "zstd") -> None:
        if compression not in COMPRESSIONS:
            raise ChunkError(f"chunk compression: expected one of {list(COMPRESSIONS)}, "
                             f"found {compression!r}")
        self.compression = compression
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.message_count = 0
        self.start_ns = 0
        self.end_ns = 0
        self._stream = stream
        self._pos = 0
        self._counts: dict[int, int] = {}
        # Chunk Index records, encoded as they are made: a ChunkIndex object kept to the
        # end cost about 2 KiB a chunk (two chunks a second), which a soak saw as a
        # steady growth of every writer's memory; its bytes are about 100
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._chunk = _Chunk(bytearray(), {})
        self._write(MAGIC)
        self._write(encode(Header(profile=profile, library=library)))

    @property
    def chunk_size(self) -> int:
        """Uncompressed bytes of the chunk in progress (0: none)."""
        return len(self._chunk.records)

    @property
    def chunk_start_ns(self) -> int:
        """Earliest log time in the chunk in progress [ns]; meaningless while it is empty."""
        return self._chunk.start_ns

    @property
    def chunk_count(self) -> int:
        return len(self._chunk_indexes)

    @property
    def position(self) -> int:
        """Bytes written so far, whole records only: where the file may be cut back to
        when a write fails half-way (a full disk) [bytes]."""
        return self._pos

    def summary_bound(self) -> int:
        """An upper bound of what :meth:`finish` writes after the data written so far
        (the chunk in progress not included) [bytes].

        Schemas and channels are written again, and per chunk a Chunk Index of 58
        bytes, its compression's name and 10 bytes per channel it holds.
        """
        fixed = 1024  # Data End, Statistics' fixed fields, Summary Offsets, Footer, magic
        schemas = sum(len(s.name) + len(s.data) + len(s.encoding) + 24
                      for s in self.schemas.values())
        channels = sum(len(c.topic) + len(c.message_encoding) + 24
                       + sum(len(k) + len(v) + 8 for k, v in c.metadata.items())
                       for c in self.channels.values())
        per_chunk = 80 + 10 * len(self.channels) + len(self.compression)
        return (fixed + schemas + channels + 10 * len(self.channels)
                + per_chunk * len(self._chunk_indexes)
                + 64 * (len(self._metadata_indexes) + len(self._attachment_indexes)))

    def schema(self, schema: Schema) -> None:
        """Write ``schema`` (once; an identical repeat is ignored).

        :raises McapWriteError: when its id is another schema's.
        """
        known = self.schemas.get(schema.id)
        if known is not None:
            if not same_schema(known, schema):
                raise McapWriteError(f"schema id {schema.id}: {known.name} already, "
                                     f"found {schema.name}")
            return
        self.schemas[schema.id] = schema
        self._write(encode(schema))

    def channel(self, channel: Channel) -> None:
        """Write ``channel`` (once; an identical repeat is ignored).

        :raises McapWriteError: when its id is another channel's.
        """
        known = self.channels.get(channel.id)
        if known is not None:
            if not same_channel(known, channel):
                raise McapWriteError(f"channel id {channel.id}: {known.topic} already, "
                                     f"found {channel.topic}")
            return
        self.channels[channel.id] = channel
        self._write(encode(channel))

    def message(self, channel_id: int, log_time: int, data: bytes,
                publish_time: int | None = None, sequence: int = 0) -> None:
        """Add one message to the chunk in progress (the hot path: no checks).

        :param channel_id: a channel written before.
        :param log_time: when it was recorded [ns]; also its publish time unless given.
        """
        chunk = self._chunk
        records = chunk.records
        if records:
            if log_time < chunk.start_ns:
                chunk.start_ns = log_time
            elif log_time > chunk.end_ns:
                chunk.end_ns = log_time
        else:
            chunk.start_ns = chunk.end_ns = log_time
        entries = chunk.indexes.get(channel_id)
        if entries is None:
            entries = chunk.indexes[channel_id] = array("Q")
        entries.append(log_time)
        entries.append(len(records))
        records += _MESSAGE.pack(OP_MESSAGE, MESSAGE_FIXED + len(data), channel_id, sequence,
                                 log_time, log_time if publish_time is None else publish_time)
        records += data

    def end_chunk(self) -> bool:
        """Compress the chunk in progress and write it with its message indexes.

        :return: whether there was a chunk to write.
        """
        chunk = self._chunk
        if not chunk.records:
            return False
        self._chunk = _Chunk(bytearray(), {})
        data, index = encode_chunk(bytes(chunk.records), chunk.indexes, chunk.start_ns,
                                   chunk.end_ns, self.compression)
        self.copy_chunk(index, data)
        return True

    def drop_chunk(self) -> int:
        """Forget the chunk in progress (its writer stopped); the messages dropped."""
        dropped = sum(len(e) // 2 for e in self._chunk.indexes.values())
        self._chunk = _Chunk(bytearray(), {})
        return dropped

    def copy_chunk(self, index: ChunkIndex, data: bytes) -> None:
        """Write a whole chunk as it is: ``data`` is the Chunk record and its Message
        Index records, ``index`` their Chunk Index in the file they come from.

        The channels of its messages must have been written; the ids in ``data`` are
        not looked at, only the message indexes are counted.

        :raises McapWriteError: when ``data`` does not match ``index``.
        """
        if len(data) != index.chunk_length + index.message_index_length:
            raise McapWriteError(f"chunk of {len(data)} bytes, its index says "
                                 f"{index.chunk_length} + {index.message_index_length}")
        counts = message_counts(data[index.chunk_length:])
        shift = self._pos - index.chunk_start_offset
        self._write(data)
        self._chunk_indexes.append(encode(ChunkIndex(
            message_start_time=index.message_start_time,
            message_end_time=index.message_end_time,
            chunk_start_offset=index.chunk_start_offset + shift,
            chunk_length=index.chunk_length,
            message_index_offsets={k: v + shift for k, v in index.message_index_offsets.items()},
            message_index_length=index.message_index_length,
            compression=index.compression,
            compressed_size=index.compressed_size,
            uncompressed_size=index.uncompressed_size)))
        added = sum(counts.values())
        if not added:
            return
        for channel_id, count in counts.items():
            self._counts[channel_id] = self._counts.get(channel_id, 0) + count
        if self.message_count:
            self.start_ns = min(self.start_ns, index.message_start_time)
            self.end_ns = max(self.end_ns, index.message_end_time)
        else:
            self.start_ns, self.end_ns = index.message_start_time, index.message_end_time
        self.message_count += added

    def metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a Metadata record (and index it)."""
        record = encode(Metadata(name=name, metadata=dict(data)))
        self._metadata_indexes.append(MetadataIndex(offset=self._pos, length=len(record),
                                                    name=name))
        self._write(record)

    def attachment(self, attachment: Attachment) -> None:
        """Write an Attachment record (and index it)."""
        record = encode(attachment)
        self._attachment_indexes.append(AttachmentIndex(
            offset=self._pos, length=len(record), log_time=attachment.log_time,
            create_time=attachment.create_time, data_size=len(attachment.data),
            name=attachment.name, media_type=attachment.media_type))
        self._write(record)

    def finish(self) -> None:
        """End the chunk in progress, then write Data End, the summary, the footer and
        the magic. The stream is left open."""
        self.end_chunk()
        self._write(encode(DataEnd(data_section_crc=0)))
        summary_start = self._pos
        statistics = Statistics(
            message_count=self.message_count, schema_count=len(self.schemas),
            channel_count=len(self.channels), attachment_count=len(self._attachment_indexes),
            metadata_count=len(self._metadata_indexes), chunk_count=len(self._chunk_indexes),
            message_start_time=self.start_ns, message_end_time=self.end_ns,
            channel_message_counts=dict(self._counts))
        groups: list[tuple[int, list[bytes]]] = [
            (OP_SCHEMA, [encode(r) for r in self.schemas.values()]),
            (OP_CHANNEL, [encode(r) for r in self.channels.values()]),
            (OP_STATISTICS, [encode(statistics)]),
            (OP_CHUNK_INDEX, self._chunk_indexes),
            (OP_ATTACHMENT_INDEX, [encode(r) for r in self._attachment_indexes]),
            (OP_METADATA_INDEX, [encode(r) for r in self._metadata_indexes]),
        ]
        summary = bytearray()
        offsets: list[SummaryOffset] = []
        for opcode, records in groups:
            if not records:
                continue
            start = len(summary)
            for record in records:
                summary += record
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=len(summary) - start))
        summary_offset_start = summary_start + len(summary)
        for offset in offsets:
            summary += encode(offset)
        prefix = _FOOTER_PREFIX.pack(OP_FOOTER, _FOOTER_BODY, summary_start, summary_offset_start)
        crc = zlib.crc32(prefix, zlib.crc32(summary))
        self._write(bytes(summary))
        self._write(encode(Footer(summary_start=summary_start,
                                  summary_offset_start=summary_offset_start, summary_crc=crc)))
        self._write(MAGIC)

    def _write(self, data: bytes) -> None:
        self._stream.write(data)
        self._pos += len(data)
