"""Rebuild a bag cut short by a crash or a power loss.

An MCAP file is the magic, then records ``opcode (u8) | length (u64, LE) | body``:
the header, schemas, channels and messages, the messages grouped in chunks
(compressed or not, with a CRC of the uncompressed records) each followed by its
message indexes; then ``DataEnd``, the summary (schemas, channels, statistics,
chunk indexes again), the footer that points at the summary, and the magic again.
A writer killed mid-run leaves the data section without its end: no summary, no
index, no footer, and perhaps a last record cut in the middle. Readers that start
from the footer (Foxglove, ``mcap.reader.make_reader``, rosbags) refuse such a
file, yet every finished chunk is in it.

Recovery reads the records from the start, in file order, and keeps every complete
one: schemas and channels, messages at top level or in a chunk whose CRC checks
(a chunk counts whole or not at all), metadata and attachments. Of a last chunk
cut short (a power loss mid-write) it keeps the complete messages of the part that
is on disk, which no CRC vouches for. It stops at the first record that is cut or
is no MCAP record; from there on is the dropped tail. The records kept are written
to a new, complete MCAP (summary, chunk and message indexes) beside the original,
with the original's schema and channel ids (a part keeps the ids it claimed, so
the join still copies its chunks unchanged, :mod:`qf_bag.join`); then the
original is kept as ``<file>.damaged`` (a hard link, so at every moment one name
holds it) and the rebuilt file takes its name atomically. Parts
(``parts/<name>_<k>.mcap``) are rebuilt the same way, by :func:`recover_split`
when the join finds them cut short.

A bag folder is complete when every split has a summary and ``metadata.yaml``
lists them all with the counts of their summaries; a complete folder is left
untouched. Otherwise damaged splits are rebuilt, splits with nothing readable are
moved aside (``.damaged``), and ``metadata.yaml`` is written over the rest
(:mod:`qf_bag.metadata`). A split being written by a live recorder is refused.
"""

from __future__ import annotations

import enum
import os
import shutil
import struct
import zlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO, TypeAlias

import lz4.frame
import zstandard
from mcap.records import Attachment, Channel, Message, Metadata, Schema

from .errors import (
    BagInUseError,
    DiskFullError,
    NotABagError,
    SplitIncompleteError,
    is_disk_full,
)
from .mcap_write import (
    OP_ATTACHMENT,
    OP_CHANNEL,
    OP_CHUNK,
    OP_DATA_END,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE,
    OP_METADATA,
    OP_SCHEMA,
    RECORD_HEADER,
    ChunkError,
    McapOut,
    decompress,
)
from .metadata import (
    MAGIC,
    METADATA_FILE,
    SplitInfo,
    metadata_is_current,
    read_split,
    write_metadata,
)
from .splits import (
    MCAP_SUFFIX,
    check_not_in_use,
    drop_stale_reserves,
    split_files,
    split_in_use,
    sync_folder,
)

DAMAGED_SUFFIX = ".damaged"
"""Appended to the name of an original kept aside: ``<split>.mcap.damaged``."""
REBUILDING_SUFFIX = ".recovering"
"""Appended to the name of a rebuilt split until it replaces the original."""
REBUILT_CHUNK_BYTES = 1 << 20
"""Uncompressed chunk size of a rebuilt split [bytes]; nothing is being recorded then.
Rebuilt chunks are zstd-compressed whatever the original used: it pays on every run
measured (about 4.7 times smaller)."""
REBUILT_COMPRESSION = "zstd"
LAST_SPEC_OPCODE = 0x0F
FIRST_PRIVATE_OPCODE = 0x80
"""Opcodes from here on are private to an application and skipped, as the spec says."""



class SplitStatus(enum.Enum):
    """What recovery found in one split."""

    COMPLETE = "complete"
    """It had its summary: left as it was."""
    REBUILT = "rebuilt"
    """Cut short: rebuilt from its complete records, the original kept aside."""
    UNREADABLE = "unreadable"
    """Not one message could be read from it."""


@dataclass(frozen=True)
class SplitReport:
    """What recovery found in, and did to, one MCAP split.

    :ivar message_counts: messages per topic, of the split as it is now.
    :ivar start_ns: first stamp [ns since epoch]; ``None`` without messages.
    :ivar end_ns: last stamp [ns since epoch]; ``None`` without messages.
    :ivar size: size of the file as found [bytes].
    :ivar dropped_bytes: bytes of the tail from the first cut or unreadable record on.
    :ivar salvaged: messages taken from a chunk cut short (no CRC to check them by).
    :ivar orphans: complete messages dropped because their channel record was lost.
    :ivar kept_as: where the original is kept when it was rebuilt or moved aside.
    :ivar reason: why it was not complete, in words; empty when it was.
    """

    file: Path
    status: SplitStatus
    message_counts: Mapping[str, int]
    start_ns: int | None
    end_ns: int | None
    size: int
    dropped_bytes: int = 0
    salvaged: int = 0
    orphans: int = 0
    kept_as: Path | None = None
    reason: str = ""

    @property
    def message_count(self) -> int:
        return sum(self.message_counts.values())


@dataclass(frozen=True)
class BagReport:
    """What :func:`recover_bag` found in, and did to, a bag folder or one MCAP file.

    :ivar metadata_written: ``metadata.yaml`` was missing or stale and was written.
    """

    path: Path
    splits: tuple[SplitReport, ...]
    metadata_written: bool = False

    @property
    def complete(self) -> bool:
        """It was complete already and nothing was written."""
        return (not self.metadata_written and bool(self.splits)
                and all(s.status is SplitStatus.COMPLETE for s in self.splits))

    @property
    def readable(self) -> bool:
        """Something of it can be read (it was complete, or something was recovered)."""
        return any(s.status is not SplitStatus.UNREADABLE for s in self.splits)

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages per topic over the readable splits."""
        counts: dict[str, int] = {}
        for split in self.splits:
            for topic, count in split.message_counts.items():
                counts[topic] = counts.get(topic, 0) + count
        return counts

    @property
    def message_count(self) -> int:
        return sum(s.message_count for s in self.splits)

    @property
    def start_ns(self) -> int | None:
        return min((s.start_ns for s in self.splits if s.start_ns is not None), default=None)

    @property
    def end_ns(self) -> int | None:
        return max((s.end_ns for s in self.splits if s.end_ns is not None), default=None)

    @property
    def dropped_bytes(self) -> int:
        return sum(s.dropped_bytes for s in self.splits)


# --------------------------------------------------------------------------
# Records
# --------------------------------------------------------------------------

Record: TypeAlias = Schema | Channel | Message | Metadata | Attachment
"""The records recovery keeps, as the ``mcap`` library models them."""


class _Cut(Exception):
    """A body ends before the field being read."""


class _Body:
    """Little-endian fields of one record body, each checked against its end."""

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.pos = 0

    def take(self, size: int) -> bytes:
        if size < 0 or self.pos + size > len(self.data):
            raise _Cut(f"{size} bytes wanted at {self.pos} of {len(self.data)}")
        out = self.data[self.pos:self.pos + size]
        self.pos += size
        return out

    def u16(self) -> int:
        return int(struct.unpack("<H", self.take(2))[0])

    def u32(self) -> int:
        return int(struct.unpack("<I", self.take(4))[0])

    def u64(self) -> int:
        return int(struct.unpack("<Q", self.take(8))[0])

    def string(self) -> str:
        return self.take(self.u32()).decode("utf-8")

    def string_map(self) -> dict[str, str]:
        entries = _Body(self.take(self.u32()))
        out = {}
        while entries.pos < len(entries.data):
            key = entries.string()
            out[key] = entries.string()
        return out

    def rest(self) -> bytes:
        return self.take(len(self.data) - self.pos)


def _parse(opcode: int, body: bytes) -> Record | None:
    """The record of ``opcode`` in ``body``; ``None`` for records recovery has no use for.

    :raises _Cut: when the body is shorter than its fields.
    :raises UnicodeDecodeError: when a string is not UTF-8.
    """
    b = _Body(body)
    if opcode == OP_SCHEMA:
        return Schema(id=b.u16(), name=b.string(), encoding=b.string(), data=b.take(b.u32()))
    if opcode == OP_CHANNEL:
        return Channel(id=b.u16(), schema_id=b.u16(), topic=b.string(),
                       message_encoding=b.string(), metadata=b.string_map())
    if opcode == OP_MESSAGE:
        return Message(channel_id=b.u16(), sequence=b.u32(), log_time=b.u64(),
                       publish_time=b.u64(), data=b.rest())
    if opcode == OP_METADATA:
        return Metadata(name=b.string(), metadata=b.string_map())
    if opcode == OP_ATTACHMENT:
        log_time, create_time, name, media_type = b.u64(), b.u64(), b.string(), b.string()
        return Attachment(log_time=log_time, create_time=create_time, name=name,
                          media_type=media_type, data=b.take(b.u64()))
    return None


def _inner_records(data: bytes, *, partial: bool) -> list[Record]:
    """The records packed in a chunk's uncompressed ``data``.

    :param partial: ``data`` is the start of a chunk cut short: stop at the first
        incomplete record instead of refusing the chunk.
    :raises _Cut: when a record is incomplete and ``partial`` is not set.
    """
    records: list[Record] = []
    pos = 0
    while pos < len(data):
        if pos + RECORD_HEADER > len(data):
            if partial:
                break
            raise _Cut(f"record header cut at {pos} of {len(data)}")
        opcode, length = struct.unpack_from("<BQ", data, pos)
        end = pos + RECORD_HEADER + length
        if end > len(data) or not _known_opcode(opcode):
            if partial:
                break
            raise _Cut(f"record 0x{opcode:02x} of {length} bytes at {pos} of {len(data)}")
        try:
            record = _parse(opcode, data[pos + RECORD_HEADER:end])
        except (_Cut, UnicodeDecodeError):
            if partial:
                break
            raise
        if record is not None:
            records.append(record)
        pos = end
    return records


def _known_opcode(opcode: int) -> bool:
    return OP_HEADER <= opcode <= LAST_SPEC_OPCODE or opcode >= FIRST_PRIVATE_OPCODE


def _decompress_prefix(compression: str, data: bytes) -> bytes:
    """As much of the start of a cut-short compressed chunk as can be decoded."""
    if compression == "":
        return data
    try:
        if compression == "zstd":
            return bytes(zstandard.ZstdDecompressor().decompressobj().decompress(data))
        if compression == "lz4":
            return bytes(lz4.frame.LZ4FrameDecompressor().decompress(data))
    except (zstandard.ZstdError, RuntimeError, ValueError):
        pass
    return b""


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    """A whole chunk's records.

    :raises _Cut: on an unknown compression or data that does not decode.
    """
    try:
        return decompress(compression, data, size)
    except ChunkError as error:
        raise _Cut(str(error)) from error


@dataclass
class McapScan:
    """Every complete record of an MCAP stream, from the start, in file order.

    Iterate :meth:`records`; afterwards :attr:`end` is the byte after the last
    record kept and :attr:`reason` says where and why reading stopped.
    """

    stream: BinaryIO
    size: int
    profile: str = ""
    library: str = ""
    end: int = 0
    reason: str = ""
    salvaged: int = 0
    _pos: int = field(default=0, init=False)

    def _read(self, size: int) -> bytes:
        data = self.stream.read(size)
        self._pos += len(data)
        return data

    def records(self) -> Iterator[Record]:
        if self._read(len(MAGIC)) != MAGIC:
            self.reason = "empty file" if self.size == 0 else "not an MCAP file (no magic)"
            return
        self.end = self._pos
        first = True
        while True:
            start = self._pos
            head = self._read(RECORD_HEADER)
            if len(head) < RECORD_HEADER:
                self.reason = (f"ends after byte {start}, at the end of a record" if not head
                               else f"cut in a record header at byte {start}")
                return
            opcode, length = struct.unpack("<BQ", head)
            if not _known_opcode(opcode) or (first and opcode != OP_HEADER):
                self.reason = f"byte {start}: no MCAP record (opcode 0x{opcode:02x})"
                return
            if length > self.size - self._pos:
                self.reason = f"record 0x{opcode:02x} at byte {start} cut short"
                if opcode == OP_CHUNK:
                    yield from self._salvage(self._read(self.size - self._pos))
                return
            body = self._read(length)
            try:
                kept = list(self._interpret(opcode, body, first))
            except (_Cut, UnicodeDecodeError) as error:
                self.reason = f"record 0x{opcode:02x} at byte {start} damaged ({error})"
                return
            yield from kept
            self.end = self._pos
            first = False
            if opcode == OP_DATA_END:
                self.reason = f"data section complete; the summary after byte {start} is cut"
                return
            if opcode == OP_FOOTER:
                self.reason = f"footer at byte {start} without a summary"
                return

    def _interpret(self, opcode: int, body: bytes, first: bool) -> Iterator[Record]:
        if first:
            b = _Body(body)
            self.profile, self.library = b.string(), b.string()
            return
        if opcode != OP_CHUNK:
            record = _parse(opcode, body)
            if record is not None:
                yield record
            return
        b = _Body(body)
        _, _, size, crc = b.u64(), b.u64(), b.u64(), b.u32()
        compression = b.string()
        data = _decompress(compression, b.take(b.u64()), size)
        if len(data) != size or (crc and zlib.crc32(data) != crc):
            raise _Cut("chunk CRC or size does not match its records")
        yield from _inner_records(data, partial=False)

    def _salvage(self, body: bytes) -> Iterator[Record]:
        """The complete records at the start of a chunk cut short, of which ``body`` is left."""
        b = _Body(body)
        try:
            b.take(8 + 8 + 8 + 4)  # stamps, size, crc: of the whole chunk, no use now
            compression = b.string()
            declared = b.u64()
        except (_Cut, UnicodeDecodeError):
            return
        data = body[b.pos:b.pos + declared]
        records = _inner_records(_decompress_prefix(compression, data), partial=True)
        self.salvaged = sum(isinstance(r, Message) for r in records)
        if records:
            self.reason += f"; {self.salvaged} messages taken from its start"
        yield from records


# --------------------------------------------------------------------------
# One split
# --------------------------------------------------------------------------

@dataclass
class _Rebuild:
    """Writes the records of a scan to a new MCAP, with the ids they had."""

    stream: BinaryIO
    out: McapOut | None = None
    topics: dict[int, str] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    orphans: int = 0

    def start(self, profile: str, library: str) -> None:
        self.out = McapOut(self.stream, profile=profile, library=_rebuilt_library(library),
                           compression=REBUILT_COMPRESSION)

    def add(self, record: Record) -> None:
        out = self.out
        assert out is not None, "start() before add()"
        if isinstance(record, Message):
            self._message(out, record)
        elif isinstance(record, Schema):
            if record.id not in out.schemas:
                out.schema(record)
        elif isinstance(record, Channel):
            if record.id not in out.channels:
                schema_id = record.schema_id if record.schema_id in out.schemas else 0
                out.channel(Channel(id=record.id, schema_id=schema_id, topic=record.topic,
                                    message_encoding=record.message_encoding,
                                    metadata=record.metadata))
                self.topics[record.id] = record.topic
                self.counts.setdefault(record.topic, 0)
        elif isinstance(record, Metadata):
            out.metadata(record.name, record.metadata)
        else:
            out.attachment(record)

    def _message(self, out: McapOut, message: Message) -> None:
        topic = self.topics.get(message.channel_id)
        if topic is None:
            self.orphans += 1
            return
        out.message(message.channel_id, message.log_time, message.data,
                    message.publish_time, message.sequence)
        if out.chunk_size >= REBUILT_CHUNK_BYTES:
            out.end_chunk()
        self.counts[topic] += 1
        stamp = message.log_time
        self.start_ns = stamp if self.start_ns is None else min(self.start_ns, stamp)
        self.end_ns = stamp if self.end_ns is None else max(self.end_ns, stamp)


def _complete_report(file: Path, info: SplitInfo) -> SplitReport:
    counts: dict[str, int] = {}
    for topic in info.topics:
        counts[topic.name] = counts.get(topic.name, 0) + topic.message_count
    has = info.message_count > 0
    return SplitReport(file, SplitStatus.COMPLETE, counts, info.start_ns if has else None,
                       info.end_ns if has else None, file.stat().st_size)


def recover_split(file: Path) -> SplitReport:
    """Rebuild the MCAP ``file`` when it has no summary; a complete one is left untouched.

    The rebuilt file takes the name ``file``; the original is kept as
    ``file.damaged`` (or ``.damaged.N``, never overwriting). When nothing could be
    read, ``file`` is left as it is and the report says :attr:`SplitStatus.UNREADABLE`.

    :raises BagInUseError: when a live recorder is writing ``file``.
    """
    if split_in_use(file):
        raise BagInUseError(f"{file}: being recorded by a running recorder")
    try:
        return _complete_report(file, read_split(file))
    except SplitIncompleteError as error:
        cause = str(error)
    size = file.stat().st_size
    tmp = file.with_name(file.name + REBUILDING_SUFFIX)
    try:
        with file.open("rb") as source:
            scan = McapScan(source, size)
            with tmp.open("wb") as out:
                rebuild = _Rebuild(out)
                for record in scan.records():
                    if rebuild.out is None:
                        rebuild.start(scan.profile, scan.library)
                    rebuild.add(record)
                if rebuild.out is not None:
                    rebuild.out.finish()
                out.flush()
                os.fsync(out.fileno())
    except BaseException as error:  # nothing half-written stays behind
        tmp.unlink(missing_ok=True)
        if is_disk_full(error):
            raise DiskFullError(error.errno, f"{file}: no room to rebuild it beside "  # type: ignore[attr-defined]
                                f"itself ({size >> 10} KiB); it is left as it was") from error
        raise
    dropped = size - scan.end
    reason = f"{cause.removeprefix(f'{file}: ')}; {scan.reason}"
    if not any(rebuild.counts.values()):
        tmp.unlink()
        return SplitReport(file, SplitStatus.UNREADABLE, {}, None, None, size,
                           dropped_bytes=size, orphans=rebuild.orphans, reason=reason)
    kept = _free_name(file.with_name(file.name + DAMAGED_SUFFIX))
    _keep_original(file, kept)
    tmp.replace(file)
    sync_folder(file.parent)
    return SplitReport(file, SplitStatus.REBUILT, dict(rebuild.counts), rebuild.start_ns,
                       rebuild.end_ns, size, dropped_bytes=dropped, salvaged=scan.salvaged,
                       orphans=rebuild.orphans, kept_as=kept, reason=reason)


def _rebuilt_library(library: str) -> str:
    return f"{library} (rebuilt by qf_bag.recovery)" if library else "qf_bag.recovery"


def _free_name(path: Path) -> Path:
    """``path``, or ``path.N`` for the first N that does not exist."""
    candidate, n = path, 1
    while candidate.exists():
        candidate = path.with_name(f"{path.name}.{n}")
        n += 1
    return candidate


def _keep_original(file: Path, kept: Path) -> None:
    """A second name for ``file``'s bytes (a hard link; a copy where links are refused)."""
    try:
        os.link(file, kept)
    except OSError:
        shutil.copy2(file, kept)


# --------------------------------------------------------------------------
# A bag
# --------------------------------------------------------------------------

def recover_bag(path: Path) -> BagReport:
    """Make the bag folder (or the single MCAP file) ``path`` complete, as far as its bytes allow.

    A folder: every split without a summary is rebuilt (:func:`recover_split`); when
    something is readable, splits with nothing readable are moved aside
    (``.damaged``) and ``metadata.yaml`` is (re)written over the others if it is
    missing or stale. A complete folder is left untouched. One ``.mcap`` file: only
    that file is rebuilt; no ``metadata.yaml`` is written for it.

    :raises NotABagError: when ``path`` is neither a bag folder nor an ``.mcap`` file.
    :raises BagInUseError: when a live recorder is writing into it.
    """
    if path.is_file():
        if path.suffix != MCAP_SUFFIX:
            raise NotABagError(f"{path}: expected a bag folder or an .mcap file, found a file")
        return BagReport(path, (recover_split(path),))
    if not path.is_dir():
        raise NotABagError(f"{path}: no such bag folder or .mcap file")
    files = split_files(path)
    if not files and not (path / METADATA_FILE).is_file():
        raise NotABagError(f"{path}: not a bag folder (no {METADATA_FILE}, no {MCAP_SUFFIX} file)")
    check_not_in_use(path)
    drop_stale_reserves(path)  # room a killed writer kept: the rebuilt files may need it
    reports = [recover_split(file) for file in files]
    if not any(r.status is not SplitStatus.UNREADABLE for r in reports):
        return BagReport(path, tuple(reports))
    reports = [move_aside(r) if r.status is SplitStatus.UNREADABLE else r for r in reports]
    infos = [read_split(r.file) for r in reports if r.status is not SplitStatus.UNREADABLE]
    written = not metadata_is_current(path, infos)
    if written:
        write_metadata(path, infos)
    return BagReport(path, tuple(reports), metadata_written=written)


def move_aside(report: SplitReport) -> SplitReport:
    """Rename the split of an :attr:`SplitStatus.UNREADABLE` report to ``<file>.damaged``
    (or ``.damaged.N``), out of the way of readers; the report says where it went."""
    kept = _free_name(report.file.with_name(report.file.name + DAMAGED_SUFFIX))
    report.file.rename(kept)
    return SplitReport(report.file, report.status, {}, None, None, report.size,
                       dropped_bytes=report.dropped_bytes, orphans=report.orphans,
                       kept_as=kept, reason=report.reason)

