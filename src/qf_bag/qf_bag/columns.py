"""Chosen fields of every message of some topics, decoded column by column.

Decoding each message into a Python object (``rosbags`` ``deserialize``) costs
about 25 µs a message, which is most of the analysis of a long run: a 10-minute
run of seven quadcopters records some 700,000 odometry, control and status
messages. :func:`read_columns` instead keeps the serialized bytes of a topic and
walks the message definition once for a whole batch of messages: every field is
located by offset arithmetic on numpy arrays (one offset per message), and only
the fields asked for are gathered, one numpy array each. The serialized bytes
come from :mod:`.mcap_scan` (one pass over the splits) when the bag is closed
MCAP, and from rosbags' reader otherwise.

CDR as rmw writes ROS 2 messages (XCDR1): a 4-byte encapsulation header (byte 1
is 1 for little endian), then the fields in order, each primitive aligned to its
size (at most 8 bytes) counted from the end of the header; a string is a uint32
length (including the NUL) and the bytes; a fixed array its elements; a
sequence a uint32 count, then its elements, aligned to the element size when
there is at least one.

A field is named by its dotted path in the message definition
(``pose.pose.position.x``). It may be a primitive, a string, a fixed array or a
sequence of primitives. Message definitions come from the bag (the recorder
embeds them), so no workspace is needed.

Messages that cannot be decoded
-------------------------------
A bag holds what was published, and any process on the domain can publish any
bytes on a topic: rmw hands the recorder the serialized buffer as it came. A
message is decoded only when its whole definition reads from its bytes, as
rosbags' deserializer requires it: the header ``00 01`` (plain little-endian
CDR), every field inside the message, every string of length at least 1 with
its NUL terminator and UTF-8 text, every sequence count within what is left,
and at most 3 bytes of padding after the last field. So the whole message is
walked, not only up to the fields asked for (the fields not asked for cost an
addition each, not a gather). A message that fails is *skipped*: left out of
its topic's columns and counted in :class:`SkippedMessages` with the reason of
the first; the rest of its batch, its topic and the bag are read as usual. The
one difference from rosbags: big-endian CDR (header ``00 00``, which rmw does
not write on the machines qf runs on) is skipped, not decoded.

A damaged *file* is not a malformed message: a split the scan refuses (a chunk
failing its CRC, a truncated record) is named in :attr:`BagColumns.file_notes`
and read by rosbags, whose own errors stay errors (:class:`~.errors.BagError`).
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Nodetype
from rosbags.typesys.store import Typestore

from .errors import BagError, BagTypeError
from .mcap_scan import Messages, ScanError, scan_messages

Column = npt.NDArray[Any]
"""One field over a topic's messages: (N,) numbers or strings (object), (N, L) for a
fixed array, (N,) object array of 1-D arrays for a sequence."""

Selector = Callable[[str, str], Sequence[str]]
"""(topic, message type) -> the field paths to read from it (empty: not read)."""

BATCH = 4096
"""Messages decoded together; bounds the memory held in serialized bytes."""
CDR_HEADER = 4
"""Bytes of the CDR encapsulation header before the first field."""
LITTLE_ENDIAN = 1
"""Byte 1 of the encapsulation header of little-endian CDR."""
MAX_PADDING = 3
"""Bytes a message may hold after its last field (rmw pads to 4; rosbags allows 3)."""

_DTYPES: dict[str, np.dtype[Any]] = {
    name: np.dtype(code) for name, code in (
        ("bool", "?"), ("byte", "u1"), ("char", "u1"), ("int8", "i1"), ("uint8", "u1"),
        ("int16", "<i2"), ("uint16", "<u2"), ("int32", "<i4"), ("uint32", "<u4"),
        ("int64", "<i8"), ("uint64", "<u8"), ("float32", "<f4"), ("float64", "<f8"))}
_UINT32 = _DTYPES["uint32"]
_STRING_LEAST = 5
"""Fewest bytes of a CDR string: its length and the NUL."""


@dataclass
class SkippedMessages:
    """Messages a reader could not decode and left out, per topic.

    :ivar counts: topic -> messages skipped.
    :ivar first: topic -> (receive time [ns since epoch], why) of the first skipped.
    """

    counts: dict[str, int] = field(default_factory=dict)
    first: dict[str, tuple[int, str]] = field(default_factory=dict)

    def add(self, topic: str, timestamp_ns: int, reason: str) -> None:
        """Count one message of ``topic`` skipped for ``reason``.

        :param timestamp_ns: its receive time [ns since epoch].
        """
        self.counts[topic] = self.counts.get(topic, 0) + 1
        self.first.setdefault(topic, (int(timestamp_ns), reason))

    @property
    def total(self) -> int:
        """Messages skipped on every topic."""
        return sum(self.counts.values())

    def __bool__(self) -> bool:
        return bool(self.counts)

    def lines(self, start_ns: int = 0) -> list[str]:
        """One line per topic, sorted: ``topic: N (first at T s: reason)``.

        :param start_ns: bag time 0 [ns since epoch]; T counts from it.
        """
        return [f"{topic}: {count} (first at {(self.first[topic][0] - start_ns) * 1e-9:.3f} s: "
                f"{self.first[topic][1]})" for topic, count in sorted(self.counts.items())]


@dataclass(frozen=True)
class TopicColumns:
    """The fields read from one topic, in receive order.

    :ivar topic: the topic.
    :ivar msgtype: its ROS type, ``pkg/msg/Type``.
    :ivar timestamp_ns: receive time of each decoded message in the bag [ns since epoch], (N,).
    :ivar fields: field path -> column (see :data:`Column`), of the decoded messages.
    """

    topic: str
    msgtype: str
    timestamp_ns: npt.NDArray[np.int64]
    fields: dict[str, Column] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.timestamp_ns)


@dataclass(frozen=True)
class BagColumns:
    """What :func:`read_columns` read.

    :ivar topics: topic -> (type, message count) of every topic in the bag, as recorded.
    :ivar columns: topic -> its columns, for the topics read.
    :ivar skipped: the messages of the topics read that could not be decoded.
    :ivar file_notes: splits the one-pass scan refused (damaged or not closed), why,
        and that rosbags read them instead.
    """

    topics: dict[str, tuple[str, int]]
    columns: dict[str, TopicColumns]
    skipped: SkippedMessages = field(default_factory=SkippedMessages)
    file_notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class DecodedBatch:
    """What :func:`decode_batch` made of N serialized messages.

    :ivar fields: path -> column of the decoded messages, in their order.
    :ivar decoded: which of the N messages were decoded, (N,) bool.
    :ivar reasons: why each message not decoded was not, in their order.
    """

    fields: dict[str, Column]
    decoded: npt.NDArray[np.bool_]
    reasons: list[str]


@contextmanager
def open_bag(path: Path) -> Iterator[AnyReader]:
    """The bag folder ``path`` opened with rosbags' ``AnyReader``, closed on exit.

    :raises BagError: when ``path`` holds no ``metadata.yaml`` or cannot be read.
    """
    if not (path / "metadata.yaml").is_file():
        raise BagError(f"{path}: not a rosbag2 bag (no metadata.yaml)")
    try:
        reader = AnyReader([path])
        reader.open()
    except Exception as error:  # rosbags raises several kinds for a broken bag
        raise BagError(f"{path}: cannot read the bag: {error}") from error
    try:
        yield reader
    finally:
        reader.close()


def read_columns(path: Path, select: Selector, optional: Collection[str] = (),
                 reader: AnyReader | None = None) -> BagColumns:
    """Read the fields ``select`` names from the bag folder ``path``, in one pass.

    A message that cannot be decoded is skipped and counted (see the module
    docstring); it never costs the rest of its topic or of the bag.

    :param path: the bag folder.
    :param select: (topic, type) -> field paths; topics with none are not read.
    :param optional: field paths a recorded type may lack (fields added to a message
        after older bags were recorded): where the bag's definition has no such field
        it is left out of the topic's columns instead of refused.
    :param reader: the bag already open (:func:`open_bag`), for a caller that reads it in
        several passes: opening one parses its metadata, seconds for a long run.
    :return: counts of every topic, the columns of the topics read, the messages skipped.
    :raises BagError: when the bag (a file of it) cannot be read.
    :raises BagTypeError: when a field is not in the type or not decodable column-wise.
    """
    if reader is None:
        with open_bag(path) as opened:
            return read_columns(path, select, optional, opened)
    counts: dict[str, tuple[str, int]] = {}
    batches: dict[str, _TopicBatches] = {}
    skipped = SkippedMessages()
    for c in reader.connections:
        _, before = counts.get(c.topic, (c.msgtype, 0))
        counts[c.topic] = (c.msgtype, before + int(c.msgcount))
        paths = tuple(p for p in select(c.topic, c.msgtype)
                      if p not in optional or has_field(reader.typestore, c.msgtype, p))
        if paths and c.topic not in batches:
            batches[c.topic] = _TopicBatches(c.topic, c.msgtype, paths, reader.typestore,
                                             skipped)
        elif c.topic in batches and batches[c.topic].msgtype != c.msgtype:
            raise BagTypeError(f"{c.topic}: recorded as {batches[c.topic].msgtype} and "
                               f"{c.msgtype}; expected one type per topic")
    scanned, notes = _scan(path, batches) if batches else (None, ())
    if scanned is not None:
        for topic, (times, data) in scanned.items():
            batches[topic].extend(times, data)
    else:  # not plain MCAP splits, or not closed: rosbags reads what it can
        wanted = [c for c in reader.connections if c.topic in batches]
        sink = {c.id: batches[c.topic] for c in wanted}
        messages = reader.messages(connections=wanted) if wanted else ()  # []: all
        try:
            for connection, timestamp, one in messages:
                sink[connection.id].add(timestamp, one)
        except BagError:
            raise
        except Exception as error:  # rosbags raises several kinds for a broken bag
            raise BagError(f"{path}: cannot read the bag: {error}") from error
    return BagColumns(counts, {topic: b.finish() for topic, b in batches.items()}, skipped,
                      notes)


def _scan(path: Path,
          batches: dict[str, _TopicBatches]) -> tuple[Messages | None, tuple[str, ...]]:
    """The wanted topics' messages by :func:`.mcap_scan.scan_messages`, each topic in
    log-time order as rosbags gives them; ``None`` when the bag is not one it reads,
    with what it refused in the files (nothing for a bag that is not plain MCAP)."""
    try:
        info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        files = [path / Path(name).name for name in info["relative_file_paths"]]
        plain = (info.get("storage_identifier") == "mcap"
                 and str(info.get("compression_mode", "") or "").lower() in ("", "none"))
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        return None, ()
    if not plain:
        return None, ()
    try:
        scanned = scan_messages(files, set(batches))
    except (OSError, ScanError) as error:
        return None, (f"{error}; read with rosbags instead",)
    for topic, (times, data) in scanned.items():
        stamps = np.asarray(times, dtype=np.int64)
        if np.any(np.diff(stamps) < 0):  # splits or chunks that overlap in time
            order = np.argsort(stamps, kind="stable")
            scanned[topic] = ([times[k] for k in order], [data[k] for k in order])
    return scanned, ()


class _TopicBatches:
    """Serialized messages of one topic, decoded every :data:`BATCH` messages."""

    def __init__(self, topic: str, msgtype: str, paths: tuple[str, ...],
                 typestore: Typestore, skipped: SkippedMessages) -> None:
        self.topic = topic
        self.msgtype = msgtype
        self.paths = paths
        self.typestore = typestore
        self.skipped = skipped
        self.times: list[int] = []
        self.data: list[bytes] = []
        self.decoded: list[dict[str, Column]] = []
        self.kept: list[npt.NDArray[np.int64]] = []

    def add(self, timestamp_ns: int, data: bytes) -> None:
        self.times.append(timestamp_ns)
        self.data.append(data)
        if len(self.data) >= BATCH:
            self._flush()

    def extend(self, times: list[int], data: list[bytes]) -> None:
        if self.data:
            self._flush()
        for start in range(0, len(data), BATCH):
            self._decode(times[start:start + BATCH], data[start:start + BATCH])

    def _flush(self) -> None:
        self._decode(self.times, self.data)
        self.times, self.data = [], []

    def _decode(self, times: list[int], data: list[bytes]) -> None:
        batch = decode_batch(self.typestore, self.msgtype, data, self.paths, self.topic)
        stamps = np.asarray(times, dtype=np.int64)
        self.decoded.append(batch.fields)
        self.kept.append(stamps[batch.decoded])
        for t_ns, reason in zip(stamps[~batch.decoded].tolist(), batch.reasons):
            self.skipped.add(self.topic, t_ns, reason)

    def finish(self) -> TopicColumns:
        if self.data or not self.decoded:
            self._flush()
        fields = {p: np.concatenate([d[p] for d in self.decoded]) for p in self.paths}
        return TopicColumns(self.topic, self.msgtype, np.concatenate(self.kept), fields)


def has_field(typestore: Typestore, msgtype: str, path: str) -> bool:
    """Whether the definition of ``msgtype`` in ``typestore`` has the dotted field ``path``."""
    fields = typestore.fielddefs.get(msgtype, ((), ()))[1]
    head, _, rest = path.partition(".")
    for name, desc in fields:
        if name == head:
            return not rest or (desc[0] == Nodetype.NAME and has_field(typestore, desc[1], rest))
    return False


def decode_batch(typestore: Typestore, msgtype: str, messages: Sequence[bytes],
                 paths: Sequence[str], what: str = "") -> DecodedBatch:
    """The fields ``paths`` of the serialized CDR ``messages`` of type ``msgtype``.

    Every message is checked whole (see the module docstring); one that cannot be
    decoded is left out of the columns, and :attr:`DecodedBatch.reasons` says why.
    With no ``paths`` this only checks the messages.

    :param typestore: holds the definition of ``msgtype`` and of the types it nests.
    :param messages: serialized messages, each with its encapsulation header.
    :param paths: dotted field paths.
    :param what: name for messages (the topic).
    :return: the columns of the messages decoded, which those are, why the others are not.
    :raises BagTypeError: on a path not in the type or not decodable column-wise.
    """
    what = what or msgtype
    data = b"".join(messages)
    lengths = np.fromiter((len(m) for m in messages), dtype=np.int64, count=len(messages))
    starts = np.cumsum(lengths) - lengths
    buf = np.frombuffer(data, dtype=np.uint8)
    walk = _Walk(typestore, data, buf, starts + CDR_HEADER, starts + lengths, set(paths), what)
    walk.fail(lengths < CDR_HEADER, "shorter than its CDR header")
    headed = np.flatnonzero(lengths >= CDR_HEADER)
    plain = np.zeros(len(messages), dtype=bool)
    plain[headed] = (buf[starts[headed]] == 0) & (buf[starts[headed] + 1] == LITTLE_ENDIAN)
    walk.fail(~plain, "not plain little-endian CDR (its header is not 00 01)")
    try:
        walk.fields(msgtype, "")
        complete = True
    except _Unwalkable as stop:
        missing = [p for p in paths if p not in walk.out]
        if missing:
            raise BagTypeError(f"{what}: {stop}; cannot read {', '.join(missing)}") from stop
        complete = False  # every field asked for was read; the rest goes unchecked
    missing = [p for p in paths if p not in walk.out]
    if missing:
        raise BagTypeError(f"{what}: {msgtype} has no field {', '.join(missing)} "
                           "(expected the dotted path of a primitive, string or array)")
    if complete:
        left = walk.end - (walk.origin + walk.rel)
        walk.fail(left < 0, "the message ends inside its fields (truncated)")
        walk.fail(left > MAX_PADDING, "longer than its fields (bytes after the last field)")
    ok = walk.ok
    fields = {p: walk.out[p] if walk.all_ok else walk.out[p][ok] for p in paths}
    return DecodedBatch(fields, ok.copy(), [walk.reasons[k] for k in walk.why[~ok].tolist()])


class _Unwalkable(Exception):
    """A field the walk cannot step over (its layout is not known here)."""


def _least_size(typestore: Typestore, desc: Any) -> int:
    """Fewest bytes a CDR value of the field description ``desc`` takes (alignment aside)."""
    kind, payload = desc
    if kind == Nodetype.BASE:
        name = payload[0]
        return _STRING_LEAST if name == "string" else (
            _DTYPES[name].itemsize if name in _DTYPES else 0)
    if kind == Nodetype.NAME:
        fields = typestore.fielddefs.get(payload, ((), ()))[1]
        return sum(_least_size(typestore, sub) for _, sub in fields)
    if kind == Nodetype.ARRAY:
        return int(payload[1]) * _least_size(typestore, payload[0])
    return 4  # a sequence: its count


class _Walk:
    """Offsets of the fields of N messages, advanced field by field (numpy, no loop on N).

    ``rel`` is each message's position relative to the end of its CDR header, the
    origin of CDR alignment. ``ok`` says which messages are still well formed; a
    message that fails a check keeps its place but is no longer gathered from, so a
    malformed length never indexes outside the bytes.
    """

    def __init__(self, typestore: Typestore, data: bytes, buf: npt.NDArray[np.uint8],
                 origin: npt.NDArray[np.int64], end: npt.NDArray[np.int64], wanted: set[str],
                 what: str) -> None:
        self.typestore = typestore
        self.data = data
        self.buf = buf
        self.origin = origin
        self.end = end
        self.rel = np.zeros(len(origin), dtype=np.int64)
        self.wanted = wanted
        self.out: dict[str, Column] = {}
        self.what = what
        self.ok = np.ones(len(origin), dtype=bool)
        self.all_ok = True
        self.why = np.full(len(origin), -1, dtype=np.int64)  # index into reasons
        self.reasons: list[str] = []

    def fail(self, bad: npt.NDArray[np.bool_], reason: str) -> None:
        """Mark the messages ``bad`` as malformed for ``reason`` (the first reason stays)."""
        new = bad & self.ok
        if not new.any():
            return
        self.why[new] = len(self.reasons)
        self.reasons.append(reason)
        self.ok &= ~new
        self.all_ok = False

    def fields(self, msgtype: str, prefix: str) -> None:
        """Walk every field of ``msgtype``, gathering those wanted."""
        try:
            definition = self.typestore.fielddefs[msgtype][1]
        except KeyError as error:
            raise _Unwalkable(f"no definition of {msgtype} in the bag") from error
        for name, desc in definition:
            path = f"{prefix}{name}"
            kind = desc[0]
            if kind == Nodetype.NAME:
                self.fields(desc[1], f"{path}.")
            elif kind == Nodetype.BASE:
                self._base(path, desc[1][0])
            elif kind == Nodetype.ARRAY:
                self._array(path, desc[1][0], int(desc[1][1]))
            else:
                self._sequence(path, desc[1][0])

    def _align(self, size: int, where: npt.NDArray[np.bool_] | None = None) -> None:
        aligned = (self.rel + (size - 1)) & ~np.int64(size - 1)
        self.rel = aligned if where is None else np.where(where, aligned, self.rel)

    def _gather(self, at: npt.NDArray[np.int64], width: int) -> npt.NDArray[np.uint8]:
        """``width`` bytes from ``at`` of every message still well formed (zeros for the rest)."""
        if self.all_ok:
            gathered: npt.NDArray[np.uint8] = self.buf[at[:, None] + np.arange(width)]
            return gathered
        raw = np.zeros((len(at), width), dtype=np.uint8)
        raw[self.ok] = self.buf[at[self.ok][:, None] + np.arange(width)]
        return raw

    def _take(self, dtype: np.dtype[Any], path: str, count: int = 1) -> Column:
        """``count`` values of ``dtype`` at ``rel`` of every message, (N,) or (N, count)."""
        width = dtype.itemsize * count
        at = self.origin + self.rel
        self.fail(at + width > self.end, f"{path}: the message ends inside this field "
                  "(truncated)")
        values: Column = self._gather(at, width).view(dtype).reshape(
            (len(at), count) if count != 1 else (len(at),))
        return values

    def _base(self, path: str, name: str) -> None:
        if name == "string":
            self._string(path, path in self.wanted)
            return
        dtype = self._dtype(path, name)
        self._align(dtype.itemsize)
        if path in self.wanted:
            self.out[path] = self._take(dtype, path)
        self.rel = self.rel + dtype.itemsize

    def _string(self, path: str, keep: bool) -> None:
        """Step over a string of every message; keep its text as a column when ``keep``."""
        self._align(4)
        length = self._take(_UINT32, path).astype(np.int64)
        start = self.origin + self.rel + 4
        self.fail((length < 1) | (start + length > self.end),
                  f"{path}: the string runs past the message")
        length = length if self.all_ok else np.where(self.ok, length, 1)
        self.fail(self._gather(start + length - 1, 1)[:, 0] != 0,
                  f"{path}: the string has no NUL terminator")
        if keep:
            self.out[path] = self._texts(start, length - 1, path)
        else:
            self._check_utf8(start, length - 1, path)
        self.rel = self.rel + 4 + length

    def _texts(self, start: npt.NDArray[np.int64], size: npt.NDArray[np.int64],
               path: str) -> Column:
        """The strings of ``size`` bytes from ``start``, '' where malformed (object array)."""
        rows = np.arange(len(start)) if self.all_ok else np.flatnonzero(self.ok)
        at, n = start[rows].tolist(), size[rows].tolist()
        data = self.data
        column = np.full(len(start), "", dtype=object)
        try:
            column[rows] = [data[a:a + k].decode() for a, k in zip(at, n)]
        except UnicodeDecodeError:  # rare: find which
            texts = [_utf8(data[a:a + k]) for a, k in zip(at, n)]
            bad = np.zeros(len(start), dtype=bool)
            bad[rows[np.array([t is None for t in texts], dtype=bool)]] = True
            self.fail(bad, f"{path}: the string is not UTF-8")
            column[rows] = [t or "" for t in texts]
        return column

    def _check_utf8(self, start: npt.NDArray[np.int64], size: npt.NDArray[np.int64],
                    path: str) -> None:
        """Fail the strings that are not UTF-8; only those with a byte >= 0x80 are decoded."""
        size = np.where(self.ok, size, 0)
        total = int(size.sum())
        if not total:
            return
        first = np.cumsum(size) - size  # each string's first byte in the flat index
        index = np.repeat(start - first, size) + np.arange(total)
        high = np.unique(np.repeat(np.arange(len(size)), size)[self.buf[index] >= 0x80])
        bad = np.zeros(len(size), dtype=bool)
        for row in high.tolist():
            a = int(start[row])
            bad[row] = _utf8(self.data[a:a + int(size[row])]) is None
        self.fail(bad, f"{path}: the string is not UTF-8")

    def _array(self, path: str, sub: Any, count: int) -> None:
        if sub[0] == Nodetype.BASE and sub[1][0] != "string":
            dtype = self._dtype(path, sub[1][0])
            self._align(dtype.itemsize)
            if path in self.wanted:
                self.out[path] = self._take(dtype, path, count)
            self.rel = self.rel + dtype.itemsize * count
            return
        if path in self.wanted:
            raise BagTypeError(f"{self.what}: {path}: arrays of strings or messages are not "
                               "decoded column-wise")
        for _ in range(count):
            self._element(path, sub)

    def _sequence(self, path: str, sub: Any) -> None:
        primitive = sub[0] == Nodetype.BASE and sub[1][0] != "string"
        if not primitive and path in self.wanted:
            raise BagTypeError(f"{self.what}: {path}: sequences of strings or messages are not "
                               "decoded column-wise")
        self._align(4)
        count = self._take(_UINT32, path).astype(np.int64)
        self.rel = self.rel + 4
        least = max(_least_size(self.typestore, sub), 1)
        self.fail(self.origin + self.rel + count * least > self.end,
                  f"{path}: the sequence runs past the message")
        count = count if self.all_ok else np.where(self.ok, count, 0)
        if not primitive:
            for k in range(int(count.max(initial=0))):
                rows = np.flatnonzero((count > k) & self.ok)
                if len(rows):
                    self._in_rows(rows, path, sub)
            return
        dtype = self._dtype(path, sub[1][0])
        self._align(dtype.itemsize, where=count > 0)
        at = self.origin + self.rel
        self.fail(at + count * dtype.itemsize > self.end,
                  f"{path}: the sequence runs past the message")
        count = count if self.all_ok else np.where(self.ok, count, 0)
        if path in self.wanted:
            total = int(count.sum())
            first = np.repeat(at, count)
            index = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
            byte = (first + index * dtype.itemsize)[:, None] + np.arange(dtype.itemsize)
            values = self.buf[byte].view(dtype).reshape(total)
            column = np.empty(len(at), dtype=object)
            if len(at):
                for k, part in enumerate(np.split(values, np.cumsum(count)[:-1])):
                    column[k] = part  # one by one: numpy would stack equal lengths
            self.out[path] = column
        self.rel = self.rel + count * dtype.itemsize

    def _element(self, path: str, sub: Any) -> None:
        """Step over one element (a string or a message) of an array or sequence."""
        if sub[0] == Nodetype.BASE and sub[1][0] == "string":
            self._string(f"{path}[]", False)
        elif sub[0] == Nodetype.NAME:
            self.fields(sub[1], f"{path}[].")
        else:
            raise _Unwalkable(f"{path}: elements of kind {sub[0]} are not walked")

    def _in_rows(self, rows: npt.NDArray[np.intp], path: str, sub: Any) -> None:
        """Step over one element of the messages ``rows`` only (a sequence's k-th element)."""
        part = _Walk(self.typestore, self.data, self.buf, self.origin[rows], self.end[rows],
                     set(), self.what)
        part.rel = self.rel[rows]
        part._element(path, sub)
        self.rel[rows] = part.rel
        for k, reason in enumerate(part.reasons):
            bad = np.zeros(len(self.ok), dtype=bool)
            bad[rows[part.why == k]] = True
            self.fail(bad, reason)

    def _dtype(self, path: str, name: str) -> np.dtype[Any]:
        try:
            return _DTYPES[name]
        except KeyError as error:
            if path in self.wanted:
                raise BagTypeError(f"{self.what}: {path}: type {name} is not decoded "
                                   "column-wise") from error
            raise _Unwalkable(f"{path}: type {name} is not walked column-wise") from error


def _utf8(raw: bytes) -> str | None:
    """``raw`` decoded as UTF-8, or None when it is not UTF-8."""
    try:
        return raw.decode()
    except UnicodeDecodeError:
        return None
