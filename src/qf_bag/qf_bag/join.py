"""Join a run's bag: the recorder's splits and the processes' parts become one split.

What is joined. During a run the bag folder holds the recorder's split(s),
``<bag>/<bag>_<k>.mcap`` (the slow topics), and one part per producing process,
``<bag>/parts/<name>_<k>.mcap`` (the 100 Hz topics, :class:`qf_bag.writer.PartWriter`).
:func:`join_bag` turns them into one rosbag2 bag: ``<bag>/<bag>_0.mcap`` and
``metadata.yaml`` listing it (messages per topic, time span, the QoS and type
hash of every topic, :mod:`qf_bag.metadata`), and removes the inputs.

How: chunk by chunk, nothing decoded. Every input's chunks are copied as they
are, the Chunk record (its compressed bytes verbatim) and its Message Index
records, and their Chunk Index is written with the new offset. That is sound
because a chunk's content refers to nothing outside it but schema and channel
ids, and every writer of a run numbers with ids of its own
(:mod:`qf_bag.splits`). The joiner checks it: an id that two inputs give to
different schemas or channels is a clash (a bag from older code, whose writers
all numbered from 1), and the later input is renumbered: each of its chunks is
decompressed, the 2-byte ids of its message (and schema, channel) records are
rewritten, and it is compressed again with its own compression; the report
names it. A chunk without message indexes gets them the same way.

Order. Chunks from different processes overlap in time. They are written in the
order of their first log time (each input's in its own order), so that a reader
walking the file meets the messages nearly in time order. The readers that
seek read in time order whatever the chunk order: the ``mcap`` library's
``SeekingReader.iter_messages()`` (``log_time_order=True``, its default) keeps a
heap of chunk indexes, keyed by their first log time, and of the messages of the
chunks it has opened, so a message is yielded only once no chunk that starts
earlier is unopened; rosbags merges the chunks' sorted messages with
``heapq.merge``. Every schema and channel is written at top level before the
first chunk, so a reader that walks the file front to back knows every channel
before its first message.

The file. Magic, Header (profile ``ros2``), Schemas, Channels, the inputs'
Metadata and Attachments, the join's own Metadata record
(:data:`JOIN_RECORD`: the inputs by name and size), the chunks, Data End, then
the summary: Schemas, Channels, Statistics (messages per channel, the time
span), Chunk Indexes, Attachment and Metadata Indexes, Summary Offsets, Footer.

Atomic, idempotent. The inputs are recovered first where a crash cut them short
(:func:`qf_bag.recovery.recover_split`: a part loses at most its last chunk);
inputs with nothing readable are moved aside (``.damaged``). The recorder's
later splits are moved into ``parts/`` (``parts/split-<bag>_<k>.mcap``), where
no rosbag2 reader looks, so that no state of an interrupted join shows a reader
a message twice. The joined file is written as ``<bag>_0.mcap.joining``,
``fsync``-ed, and renamed over ``<bag>_0.mcap`` (the recorder's first split, now
inside it); then ``metadata.yaml`` is written, then the inputs are deleted.
Run again, the join deletes a stale ``.joining`` file (its inputs are all still
there) and the inputs that a joined ``<bag>_0.mcap`` lists (by name and size);
a bag with one split and no parts is left to :func:`qf_bag.recovery.recover_bag`,
which leaves a complete bag untouched. Originals kept by recovery
(``.damaged``) are kept.

No room. The joined file needs about as much room again as its inputs; the join
checks that the file system has it before it moves or writes anything, and raises
:class:`~qf_bag.errors.DiskFullError` when not (a join cut short by a full disk
all the same deletes its ``.joining`` file and raises it too). :func:`keep_unjoined`
then makes the bag readable without copying a byte: every complete input becomes a
split of the folder by a rename (``<bag>_<k>.mcap``), and ``metadata.yaml`` lists
them, a few KiB; every rosbag2 reader reads such a bag as one (as the splits of a
restarted recorder), and :func:`join_bag` joins it later where there is room.
"""

from __future__ import annotations

import enum
import errno
import heapq
import json
import os
import shutil
import struct
import zlib
from array import array
from collections.abc import Iterator, Mapping
from contextlib import ExitStack, suppress
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import BinaryIO

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, ChunkIndex, Metadata, Schema

from .errors import BagError, DiskFullError, NotABagError, SplitIncompleteError
from .mcap_write import (
    MESSAGE_FIXED,
    OP_CHANNEL,
    OP_CHUNK,
    OP_MESSAGE,
    OP_SCHEMA,
    RECORD_HEADER,
    ChunkError,
    McapOut,
    McapWriteError,
    decompress,
    encode_chunk,
    same_channel,
    same_schema,
)
from .metadata import (
    METADATA_FILE,
    SplitInfo,
    metadata_is_current,
    read_split,
    write_metadata,
)
from .recovery import SplitReport, SplitStatus, move_aside, recover_bag, recover_split
from .splits import (
    IDS_DIR,
    check_not_in_use,
    check_parts_not_in_use,
    drop_stale_reserves,
    next_split,
    part_files,
    parts_folder,
    split_files,
    split_path,
    sync_folder,
)

JOINING_SUFFIX = ".joining"
"""Appended to the joined file's name until it is complete."""
JOIN_RECORD = "qf_bag.join"
"""Name of the joined file's Metadata record; key ``inputs``: JSON [[path, size], ...]
relative to the bag folder, key ``renumbered``: JSON [path, ...]."""
MOVED_SPLIT_PREFIX = "split-"
"""Prefix of a recorder split moved into ``parts/`` for the join."""
PROFILE = "ros2"
LIBRARY = "qf_bag.join"
MAX_ID = 0xFFFF
"""Largest schema or channel id (u16)."""
JOIN_ROOM_MARGIN = 64 << 10
"""Room the join wants beyond the size of its inputs [bytes]: ``metadata.yaml``; the joined
file is smaller than its inputs together (one header and summary instead of several)."""

_RECORD = struct.Struct("<BQ")
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_CHUNK_FIXED = struct.Struct("<QQQI")
_LOG_TIME_AT = 6  # in a Message body: channel id (u16), sequence (u32), then the log time


class JoinError(BagError):
    """The inputs cannot be joined (ids exhausted, an input inconsistent with its summary)."""


class InputKind(enum.Enum):
    """Where a joined input came from."""

    SPLIT = "split"
    """A split of the recorder."""
    PART = "part"
    """The part of a producing process."""


class JoinStatus(enum.Enum):
    """What :func:`join_bag` did."""

    JOINED = "joined"
    """Splits and parts were joined into one split."""
    RESUMED = "resumed"
    """An interrupted join's file was complete: the inputs it left were removed."""
    SINGLE = "single"
    """One split and no parts: nothing to join; recovered if it was cut short."""
    UNREADABLE = "unreadable"
    """Not one input had a readable message; left as it was."""
    UNJOINED = "unjoined"
    """No room to join: the complete inputs were made splits of the bag by renaming
    (:func:`keep_unjoined`); those cut short that could not be rebuilt stay in parts/."""


@dataclass(frozen=True)
class JoinedInput:
    """One input of a join.

    :ivar file: where it was read (it is deleted after the join).
    :ivar chunks: its chunks, copied as they were unless ``renumbered``.
    :ivar renumbered: its ids clashed with an earlier input's and were rewritten.
    """

    file: Path
    kind: InputKind
    message_count: int
    chunks: int
    renumbered: bool


@dataclass(frozen=True)
class JoinReport:
    """What :func:`join_bag` found in, and did to, a bag folder.

    :ivar output: the bag's one split.
    :ivar recovery: what recovery found in each input (or in the split, ``SINGLE``).
    :ivar message_counts: messages per topic of the bag as it is now.
    :ivar start_ns: first stamp [ns since epoch]; ``None`` without messages.
    :ivar end_ns: last stamp [ns since epoch]; ``None`` without messages.
    :ivar chunks_copied: chunks copied byte for byte.
    :ivar chunks_rewritten: chunks decompressed to renumber or index them.
    :ivar removed: inputs deleted (including those an interrupted join left).
    :ivar metadata_written: ``metadata.yaml`` was written.
    """

    bag: Path
    status: JoinStatus
    output: Path
    inputs: tuple[JoinedInput, ...] = ()
    recovery: tuple[SplitReport, ...] = ()
    message_counts: Mapping[str, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    chunks_copied: int = 0
    chunks_rewritten: int = 0
    removed: tuple[Path, ...] = ()
    metadata_written: bool = False

    @property
    def renumbered(self) -> tuple[Path, ...]:
        """Inputs whose ids clashed and were rewritten."""
        return tuple(i.file for i in self.inputs if i.renumbered)

    @property
    def message_count(self) -> int:
        return sum(self.message_counts.values())

    @property
    def readable(self) -> bool:
        return self.status is not JoinStatus.UNREADABLE

    @property
    def complete(self) -> bool:
        """It was one complete split already, and nothing was written or removed."""
        return (self.status is JoinStatus.SINGLE and not self.metadata_written
                and all(r.status is SplitStatus.COMPLETE for r in self.recovery))


def join_pending(bag: Path) -> bool:
    """Whether the bag folder ``bag`` has parts (or splits moved among them) to join."""
    return bool(part_files(bag))


def join_bag(bag: Path) -> JoinReport:
    """Make the bag folder ``bag`` one rosbag2 bag of one split, its splits and parts joined.

    See the module docstring for how, and what an interrupted join leaves.

    :raises NotABagError: when ``bag`` is not a bag folder (no split, part or
        ``metadata.yaml``).
    :raises BagInUseError: when a split or part is still being written.
    :raises JoinError: when the inputs cannot be joined; they are left as they were.
    """
    if not bag.is_dir():
        raise NotABagError(f"{bag}: no such bag folder")
    check_not_in_use(bag)
    check_parts_not_in_use(bag)
    drop_stale_reserves(bag)
    output = split_path(bag, 0)
    output.with_name(output.name + JOINING_SUFFIX).unlink(missing_ok=True)
    removed = _finish_earlier_join(bag, output)
    splits, parts = split_files(bag), part_files(bag)
    if not parts and len(splits) <= 1:
        if not splits and not (bag / METADATA_FILE).is_file():
            raise NotABagError(f"{bag}: not a bag folder (no {METADATA_FILE}, no split, "
                               "no part)")
        found = recover_bag(bag)
        _tidy_parts(bag)
        status = JoinStatus.RESUMED if removed else JoinStatus.SINGLE
        return JoinReport(bag, status, output, recovery=found.splits,
                          message_counts=found.message_counts, start_ns=found.start_ns,
                          end_ns=found.end_ns, removed=removed,
                          metadata_written=found.metadata_written)
    recovery = [recover_split(file) for file in splits + parts]
    if all(r.status is SplitStatus.UNREADABLE for r in recovery):
        return JoinReport(bag, JoinStatus.UNREADABLE, output, recovery=tuple(recovery),
                          removed=removed)
    recovery = [move_aside(r) if r.status is SplitStatus.UNREADABLE else r for r in recovery]
    _check_room(bag, [r.file for r in recovery if r.status is not SplitStatus.UNREADABLE])
    files = [_out_of_sight(bag, output, r.file) for r in recovery
             if r.status is not SplitStatus.UNREADABLE]
    inputs = [_Input.read(bag, file) for file in files]
    tables = _plan_ids(inputs)
    copied, rewritten = _write_joined(bag, output, inputs, tables)
    info = read_split(output)
    written = not metadata_is_current(bag, [info])
    if written:
        write_metadata(bag, [info])
    removed += _remove(bag, [i.file for i in inputs if i.file != output])
    counts: dict[str, int] = {}
    for topic in info.topics:
        counts[topic.name] = counts.get(topic.name, 0) + topic.message_count
    return JoinReport(
        bag, JoinStatus.JOINED, output,
        inputs=tuple(JoinedInput(i.file, i.kind, i.message_count, len(i.chunks), i.renumbered)
                     for i in inputs),
        recovery=tuple(recovery), message_counts=counts,
        start_ns=info.start_ns if info.message_count else None,
        end_ns=info.end_ns if info.message_count else None,
        chunks_copied=copied, chunks_rewritten=rewritten, removed=removed,
        metadata_written=written)


# --------------------------------------------------------------------------
# Inputs
# --------------------------------------------------------------------------

@dataclass
class _Input:
    """One complete MCAP file to join, as its summary describes it."""

    file: Path
    kind: InputKind
    size: int
    schemas: dict[int, Schema]
    channels: dict[int, Channel]
    chunks: list[ChunkIndex]
    message_count: int
    metadata: list[Metadata]
    attachments: list[Attachment]
    schema_map: dict[int, int] = field(default_factory=dict)
    channel_map: dict[int, int] = field(default_factory=dict)

    @property
    def renumbered(self) -> bool:
        return (any(k != v for k, v in self.schema_map.items())
                or any(k != v for k, v in self.channel_map.items()))

    @staticmethod
    def read(bag: Path, file: Path) -> _Input:
        """The summary of the complete file ``file``.

        :raises JoinError: when it has no readable summary.
        """
        kind = (InputKind.SPLIT if file.parent == bag or file.name.startswith(MOVED_SPLIT_PREFIX)
                else InputKind.PART)
        try:
            with file.open("rb") as stream:
                reader = make_reader(stream)
                summary = reader.get_summary()
                if summary is None or summary.statistics is None:
                    raise JoinError(f"{file}: no summary statistics")
                metadata = list(reader.iter_metadata())
                attachments = list(reader.iter_attachments())
        except (McapError, OSError, struct.error, ValueError) as error:
            raise JoinError(f"{file}: no readable summary ({error})") from error
        return _Input(
            file=file, kind=kind, size=file.stat().st_size, schemas=dict(summary.schemas),
            channels=dict(summary.channels),
            chunks=sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset),
            message_count=int(summary.statistics.message_count),
            metadata=[m for m in metadata if m.name != JOIN_RECORD], attachments=attachments)


def _check_room(bag: Path, inputs: list[Path]) -> None:
    """Refuse a join the file system has no room for (see the module docstring).

    :raises DiskFullError: naming what it needs and what is free.
    """
    needed = sum(f.stat().st_size for f in inputs) + JOIN_ROOM_MARGIN
    free = shutil.disk_usage(bag).free
    if free < needed:
        raise DiskFullError(errno.ENOSPC, f"{bag}: no room to join its {len(inputs)} files: "
                            f"{needed >> 10} KiB needed, {free >> 10} KiB free")


def keep_unjoined(bag: Path) -> JoinReport:
    """The bag readable as it is, where there is no room to join it: every complete
    split and part a split of the folder, listed in ``metadata.yaml``.

    Inputs cut short are rebuilt where there is room for it; one that cannot be stays
    where it is, unlisted (``recover_bag.py`` rebuilds it on a disk with room). Parts
    become ``<bag>_<k>.mcap`` for the next free k, in name order; recorder splits moved
    into ``parts/`` by an interrupted join go back to their names.

    :raises NotABagError: when ``bag`` is not a bag folder.
    :raises BagInUseError: when a split or part is still being written.
    :raises DiskFullError: when not even ``metadata.yaml`` can be written (the old one
        stays).
    """
    if not bag.is_dir():
        raise NotABagError(f"{bag}: no such bag folder")
    check_not_in_use(bag)
    check_parts_not_in_use(bag)
    drop_stale_reserves(bag)
    recovery = []
    for file in split_files(bag) + part_files(bag):
        try:
            recovery.append(recover_split(file))
        except DiskFullError:
            continue  # cut short, and no room to rebuild it: it waits where it is
    for report in recovery:
        if report.status is SplitStatus.UNREADABLE or report.file.parent == bag:
            continue
        moved = report.file.name.removeprefix(MOVED_SPLIT_PREFIX)
        if moved != report.file.name and not (bag / moved).exists():
            report.file.rename(bag / moved)
        else:
            report.file.rename(split_path(bag, next_split(bag)))
    sync_folder(bag)
    infos = [info for f in split_files(bag) if (info := _summary_of(f)) is not None]
    written = not metadata_is_current(bag, infos)
    if written:
        write_metadata(bag, infos)
    _tidy_parts(bag)
    counts: dict[str, int] = {}
    for info in infos:
        for topic in info.topics:
            counts[topic.name] = counts.get(topic.name, 0) + topic.message_count
    has = [i for i in infos if i.message_count]
    return JoinReport(bag, JoinStatus.UNJOINED, split_path(bag, 0), recovery=tuple(recovery),
                      message_counts=counts,
                      start_ns=min((i.start_ns for i in has), default=None),
                      end_ns=max((i.end_ns for i in has), default=None),
                      metadata_written=written)


def _summary_of(file: Path) -> SplitInfo | None:
    """What the summary of ``file`` says; None when it has none (cut short)."""
    try:
        return read_split(file)
    except SplitIncompleteError:
        return None


def _out_of_sight(bag: Path, output: Path, file: Path) -> Path:
    """A recorder split other than the first, moved into ``parts/`` (see the module doc)."""
    if file.parent != bag or file == output:
        return file
    folder = parts_folder(bag)
    folder.mkdir(exist_ok=True)
    moved = folder / f"{MOVED_SPLIT_PREFIX}{file.name}"
    file.rename(moved)
    sync_folder(folder)
    sync_folder(bag)
    return moved


@dataclass(frozen=True)
class _Tables:
    """The joined file's schemas and channels, by their (new) ids."""

    schemas: dict[int, Schema]
    channels: dict[int, Channel]


def _plan_ids(inputs: list[_Input]) -> _Tables:
    """Give every input's schemas and channels their ids in the joined file.

    An id keeps its number unless an earlier input gave it to a different schema
    (channel); then it takes the lowest id no input uses. Identical records of two
    inputs stay one record. Fills each input's ``schema_map`` and ``channel_map``.

    :raises JoinError: when no id is left.
    """
    used_schemas = {k for i in inputs for k in i.schemas}
    used_channels = {k for i in inputs for k in i.channels}
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    for inp in inputs:
        for old, schema in sorted(inp.schemas.items()):
            known = schemas.get(old)
            new = old if known is None or same_schema(known, schema) else _free(used_schemas)
            inp.schema_map[old] = new
            schemas[new] = replace(schema, id=new)
        for old, channel in sorted(inp.channels.items()):
            mapped = replace(channel, schema_id=inp.schema_map.get(channel.schema_id,
                                                                   channel.schema_id))
            known = channels.get(old)
            new = old if known is None or same_channel(known, mapped) else _free(used_channels)
            inp.channel_map[old] = new
            channels[new] = replace(mapped, id=new)
    return _Tables(schemas, channels)


def _free(used: set[int]) -> int:
    for candidate in range(1, MAX_ID + 1):
        if candidate not in used:
            used.add(candidate)
            return candidate
    raise JoinError("no schema or channel id left to renumber a clash with")


# --------------------------------------------------------------------------
# The joined file
# --------------------------------------------------------------------------

def _write_joined(bag: Path, output: Path, inputs: list[_Input],
                  tables: _Tables) -> tuple[int, int]:
    """Write the joined file beside ``output``, then rename it over ``output``.

    :return: chunks copied as they were, chunks rewritten.
    :raises JoinError: when the joined file would not hold every input message.
    """
    tmp = output.with_name(output.name + JOINING_SUFFIX)
    copied = rewritten = 0
    try:
        with tmp.open("xb") as stream, ExitStack() as sources:
            out = McapOut(stream, profile=PROFILE, library=LIBRARY)
            for schema in tables.schemas.values():
                out.schema(schema)
            for channel in tables.channels.values():
                out.channel(channel)
            for inp in inputs:
                for metadata in inp.metadata:
                    out.metadata(metadata.name, metadata.metadata)
                for attachment in inp.attachments:
                    out.attachment(attachment)
            out.metadata(JOIN_RECORD, {
                "inputs": json.dumps([[str(i.file.relative_to(bag)), i.size] for i in inputs]),
                "renumbered": json.dumps([str(i.file.relative_to(bag))
                                          for i in inputs if i.renumbered]),
            })
            opened = [sources.enter_context(i.file.open("rb")) for i in inputs]
            for k, index in _in_time_order(inputs):
                if _copy(out, opened[k], inputs[k], index):
                    copied += 1
                else:
                    rewritten += 1
            expected = sum(i.message_count for i in inputs)
            if out.message_count != expected:
                raise JoinError(f"{bag}: the joined chunks hold {out.message_count} messages, "
                                f"the inputs {expected} (messages outside chunks?); nothing "
                                "was changed")
            out.finish()
            stream.flush()
            os.fsync(stream.fileno())
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    tmp.replace(output)
    sync_folder(bag)
    return copied, rewritten


def _in_time_order(inputs: list[_Input]) -> Iterator[tuple[int, ChunkIndex]]:
    """(input number, chunk) of all inputs by first log time, each input's in file order."""
    lanes = [[(c.message_start_time, k, c) for c in inp.chunks] for k, inp in enumerate(inputs)]
    for _, k, chunk in heapq.merge(*lanes, key=lambda entry: entry[0]):
        yield k, chunk


def _copy(out: McapOut, source: BinaryIO, inp: _Input, index: ChunkIndex) -> bool:
    """Copy one chunk of ``inp`` into ``out``; byte for byte when its ids and message
    indexes allow, else rewritten (:func:`_rewrite_chunk`).

    :return: whether it was copied byte for byte.
    """
    source.seek(index.chunk_start_offset)
    data = source.read(index.chunk_length + index.message_index_length)
    if len(data) != index.chunk_length + index.message_index_length:
        raise JoinError(f"{inp.file}: chunk at byte {index.chunk_start_offset} is cut short")
    if not inp.renumbered and _indexed_in_place(index, inp.channels):
        try:
            out.copy_chunk(index, data)
            return True
        except McapWriteError:
            pass  # its message indexes are not what they claim: rebuild them
    records, new_index = _rewrite_chunk(inp.file, data[:index.chunk_length],
                                        inp.schema_map, inp.channel_map)
    out.copy_chunk(new_index, records)
    return False


def _indexed_in_place(index: ChunkIndex, channels: Mapping[int, Channel]) -> bool:
    """Whether the chunk's message indexes follow it directly, one per known channel."""
    offsets = index.message_index_offsets
    start = index.chunk_start_offset + index.chunk_length
    end = start + index.message_index_length
    return (bool(offsets) and min(offsets.values()) == start
            and all(start <= v < end and k in channels for k, v in offsets.items()))


def _rewrite_chunk(file: Path, chunk: bytes, schema_map: Mapping[int, int],
                   channel_map: Mapping[int, int]) -> tuple[bytes, ChunkIndex]:
    """The Chunk record ``chunk`` with its ids mapped, recompressed as it was, and
    message indexes built from its records.

    :raises JoinError: when the chunk does not decode or a message's channel is unknown.
    """
    try:
        opcode, length = _RECORD.unpack_from(chunk, 0)
        if opcode != OP_CHUNK or RECORD_HEADER + length != len(chunk):
            raise JoinError(f"{file}: expected a chunk record, found 0x{opcode:02x}")
        at = RECORD_HEADER
        start_ns, end_ns, size, crc = _CHUNK_FIXED.unpack_from(chunk, at)
        at += _CHUNK_FIXED.size
        (name_length,) = _U32.unpack_from(chunk, at)
        compression = chunk[at + 4:at + 4 + name_length].decode()
        at += 4 + name_length
        (packed_length,) = _U64.unpack_from(chunk, at)
        at += 8
        records = bytearray(decompress(compression, chunk[at:at + packed_length], size))
    except (struct.error, UnicodeDecodeError, ChunkError) as error:
        raise JoinError(f"{file}: a chunk does not decode ({error})") from error
    if crc and zlib.crc32(records) != crc:
        raise JoinError(f"{file}: a chunk fails its CRC")
    indexes: dict[int, array[int]] = {}
    pos = 0
    while pos < len(records):
        if pos + RECORD_HEADER > len(records):
            raise JoinError(f"{file}: a record in a chunk is cut at {pos}")
        opcode, length = _RECORD.unpack_from(records, pos)
        body = pos + RECORD_HEADER
        if body + length > len(records):
            raise JoinError(f"{file}: a record in a chunk is cut at {pos}")
        if opcode == OP_MESSAGE and length >= MESSAGE_FIXED:
            (old,) = _U16.unpack_from(records, body)
            new = channel_map.get(old)
            if new is None:
                raise JoinError(f"{file}: a message of channel {old}, which it does not list")
            _U16.pack_into(records, body, new)
            (log_time,) = _U64.unpack_from(records, body + _LOG_TIME_AT)
            entries = indexes.get(new)
            if entries is None:
                entries = indexes[new] = array("Q")
            entries.append(log_time)
            entries.append(pos)
        elif opcode == OP_SCHEMA:
            (old,) = _U16.unpack_from(records, body)
            _U16.pack_into(records, body, schema_map.get(old, old))
        elif opcode == OP_CHANNEL:
            old, schema = struct.unpack_from("<HH", records, body)
            struct.pack_into("<HH", records, body, channel_map.get(old, old),
                             schema_map.get(schema, schema))
        pos = body + length
    return encode_chunk(bytes(records), indexes, start_ns, end_ns, compression)


# --------------------------------------------------------------------------
# Clearing up
# --------------------------------------------------------------------------

def _joined_inputs(output: Path) -> list[tuple[str, int]] | None:
    """The inputs that the complete joined file ``output`` lists; ``None`` when it is
    not one (missing, cut short, or not written by a join)."""
    if not output.is_file():
        return None
    try:
        with output.open("rb") as stream:
            reader = make_reader(stream)
            if reader.get_summary() is None:
                return None
            for record in reader.iter_metadata():
                if record.name == JOIN_RECORD:
                    return [(str(p), int(n)) for p, n in json.loads(record.metadata["inputs"])]
    except (McapError, OSError, struct.error, ValueError, KeyError, TypeError):
        return None
    return None


def _finish_earlier_join(bag: Path, output: Path) -> tuple[Path, ...]:
    """Delete what a join interrupted after its rename left: the inputs its file lists."""
    listed = _joined_inputs(output)
    if listed is None:
        return ()
    leftovers = []
    for name, size in listed:
        path = bag / name
        if path != output and path.is_file() and path.stat().st_size == size:
            leftovers.append(path)
    return _remove(bag, leftovers)


def _remove(bag: Path, files: list[Path]) -> tuple[Path, ...]:
    """Delete joined inputs, then the id claims and an empty ``parts/``."""
    removed = []
    for file in files:
        if file.is_file():
            file.unlink()
            removed.append(file)
    _tidy_parts(bag)
    if removed:
        sync_folder(bag)
    return tuple(removed)


def _tidy_parts(bag: Path) -> None:
    """Remove the id claims, and ``parts/`` itself unless it keeps something (``.damaged``)."""
    folder = parts_folder(bag)
    if not folder.is_dir() or part_files(bag):
        return
    shutil.rmtree(folder / IDS_DIR, ignore_errors=True)
    with suppress(OSError):  # not empty: originals kept by recovery stay where they were
        folder.rmdir()
