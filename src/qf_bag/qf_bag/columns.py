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
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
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

_DTYPES: dict[str, np.dtype[Any]] = {
    name: np.dtype(code) for name, code in (
        ("bool", "?"), ("byte", "u1"), ("char", "u1"), ("int8", "i1"), ("uint8", "u1"),
        ("int16", "<i2"), ("uint16", "<u2"), ("int32", "<i4"), ("uint32", "<u4"),
        ("int64", "<i8"), ("uint64", "<u8"), ("float32", "<f4"), ("float64", "<f8"))}
_UINT32 = _DTYPES["uint32"]


@dataclass(frozen=True)
class TopicColumns:
    """The fields read from one topic, in receive order.

    :ivar topic: the topic.
    :ivar msgtype: its ROS type, ``pkg/msg/Type``.
    :ivar timestamp_ns: receive time of each message in the bag [ns since epoch], (N,).
    :ivar fields: field path -> column (see :data:`Column`).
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

    :ivar topics: topic -> (type, message count) of every topic in the bag.
    :ivar columns: topic -> its columns, for the topics read.
    """

    topics: dict[str, tuple[str, int]]
    columns: dict[str, TopicColumns]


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


def read_columns(path: Path, select: Selector) -> BagColumns:
    """Read the fields ``select`` names from the bag folder ``path``, in one pass.

    :param path: the bag folder.
    :param select: (topic, type) -> field paths; topics with none are not read.
    :return: counts of every topic and the columns of the topics read.
    :raises BagError: when the bag cannot be read or a message is malformed.
    :raises BagTypeError: when a field is not in the type or not decodable column-wise.
    """
    with open_bag(path) as reader:
        counts: dict[str, tuple[str, int]] = {}
        batches: dict[str, _TopicBatches] = {}
        for c in reader.connections:
            _, before = counts.get(c.topic, (c.msgtype, 0))
            counts[c.topic] = (c.msgtype, before + int(c.msgcount))
            paths = tuple(select(c.topic, c.msgtype))
            if paths and c.topic not in batches:
                batches[c.topic] = _TopicBatches(c.topic, c.msgtype, paths, reader.typestore)
            elif c.topic in batches and batches[c.topic].msgtype != c.msgtype:
                raise BagTypeError(f"{c.topic}: recorded as {batches[c.topic].msgtype} and "
                                   f"{c.msgtype}; expected one type per topic")
        scanned = _scan(path, batches) if batches else None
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
        return BagColumns(counts, {topic: b.finish() for topic, b in batches.items()})


def _scan(path: Path, batches: dict[str, _TopicBatches]) -> Messages | None:
    """The wanted topics' messages by :func:`.mcap_scan.scan_messages`, each topic in
    log-time order as rosbags gives them; ``None`` when the bag is not one it reads."""
    try:
        info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        files = [path / Path(name).name for name in info["relative_file_paths"]]
        plain = (info.get("storage_identifier") == "mcap"
                 and str(info.get("compression_mode", "") or "").lower() in ("", "none"))
        scanned = scan_messages(files, set(batches)) if plain else None
    except (OSError, KeyError, TypeError, yaml.YAMLError, ScanError):
        return None
    if scanned is None:
        return None
    for topic, (times, data) in scanned.items():
        stamps = np.asarray(times, dtype=np.int64)
        if np.any(np.diff(stamps) < 0):  # splits or chunks that overlap in time
            order = np.argsort(stamps, kind="stable")
            scanned[topic] = ([times[k] for k in order], [data[k] for k in order])
    return scanned


class _TopicBatches:
    """Serialized messages of one topic, decoded every :data:`BATCH` messages."""

    def __init__(self, topic: str, msgtype: str, paths: tuple[str, ...],
                 typestore: Typestore) -> None:
        self.topic = topic
        self.msgtype = msgtype
        self.paths = paths
        self.typestore = typestore
        self.times: list[int] = []
        self.data: list[bytes] = []
        self.decoded: list[dict[str, Column]] = []

    def add(self, timestamp_ns: int, data: bytes) -> None:
        self.times.append(timestamp_ns)
        self.data.append(data)
        if len(self.data) >= BATCH:
            self._flush()

    def extend(self, times: list[int], data: list[bytes]) -> None:
        if self.data:
            self._flush()
        self.times.extend(times)
        for start in range(0, len(data), BATCH):
            self.data = data[start:start + BATCH]
            self._flush()

    def _flush(self) -> None:
        self.decoded.append(decode_batch(self.typestore, self.msgtype, self.data, self.paths,
                                         self.topic))
        self.data = []

    def finish(self) -> TopicColumns:
        if self.data or not self.decoded:
            self._flush()
        fields = {p: np.concatenate([d[p] for d in self.decoded]) for p in self.paths}
        return TopicColumns(self.topic, self.msgtype, np.asarray(self.times, dtype=np.int64),
                            fields)


def decode_batch(typestore: Typestore, msgtype: str, messages: Sequence[bytes],
                 paths: Sequence[str], what: str = "") -> dict[str, Column]:
    """The fields ``paths`` of the serialized CDR ``messages`` of type ``msgtype``.

    :param typestore: holds the definition of ``msgtype`` and of the types it nests.
    :param messages: serialized messages, each with its encapsulation header.
    :param paths: dotted field paths.
    :param what: name for messages (the topic).
    :return: path -> column, in the order of ``messages``.
    :raises BagError: on a big-endian or truncated message.
    :raises BagTypeError: on a path not in the type or not decodable column-wise.
    """
    what = what or msgtype
    data = b"".join(messages)
    lengths = np.fromiter((len(m) for m in messages), dtype=np.int64, count=len(messages))
    starts = np.cumsum(lengths) - lengths
    if np.any(lengths < CDR_HEADER):
        raise BagError(f"{what}: a message shorter than its CDR header")
    buf = np.frombuffer(data, dtype=np.uint8)
    if np.any(buf[starts + 1] != LITTLE_ENDIAN):
        raise BagError(f"{what}: expected little-endian CDR, found another encapsulation")
    walk = _Walk(typestore, data, buf, starts + CDR_HEADER, starts + lengths, set(paths), what)
    walk.fields(msgtype, "")
    missing = [p for p in paths if p not in walk.out]
    if missing:
        raise BagTypeError(f"{what}: {msgtype} has no field {', '.join(missing)} "
                           "(expected the dotted path of a primitive, string or array)")
    return {p: walk.out[p] for p in paths}


class _Walk:
    """Offsets of the fields of N messages, advanced field by field (numpy, no loop on N).

    ``rel`` is each message's position relative to the end of its CDR header, the
    origin of CDR alignment.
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
        self.left = set(wanted)
        self.out: dict[str, Column] = {}
        self.what = what

    def fields(self, msgtype: str, prefix: str) -> None:
        """Walk the fields of ``msgtype``; stop once every wanted field is read."""
        try:
            definition = self.typestore.fielddefs[msgtype][1]
        except KeyError as error:
            raise BagTypeError(f"{self.what}: no definition of {msgtype} in the bag") from error
        for name, desc in definition:
            if not self.left:
                return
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

    def _needed(self, path: str) -> bool:
        if path in self.left:
            self.left.discard(path)
            return True
        return False

    def _align(self, size: int, where: npt.NDArray[np.bool_] | None = None) -> None:
        aligned = (self.rel + (size - 1)) & ~np.int64(size - 1)
        self.rel = aligned if where is None else np.where(where, aligned, self.rel)

    def _take(self, dtype: np.dtype[Any], count: int = 1) -> Column:
        """``count`` values of ``dtype`` at ``rel`` of every message, (N,) or (N, count)."""
        width = dtype.itemsize * count
        at = self.origin + self.rel
        if np.any(at + width > self.end):
            raise BagError(f"{self.what}: a message ends inside a field (truncated or malformed)")
        raw = self.buf[at[:, None] + np.arange(width)]
        values: Column = raw.view(dtype).reshape((len(at), count) if count != 1 else (len(at),))
        return values

    def _base(self, path: str, name: str) -> None:
        if name == "string":
            self._align(4)
            length = self._take(_UINT32).astype(np.int64)
            if self._needed(path):
                at = (self.origin + self.rel + 4).tolist()
                if np.any(self.origin + self.rel + 4 + length > self.end) or np.any(length < 1):
                    raise BagError(f"{self.what}: {path}: a string runs past its message")
                column = np.empty(len(at), dtype=object)
                column[:] = [self.data[a:a + n - 1].decode() for a, n in zip(at, length.tolist())]
                self.out[path] = column
            self.rel = self.rel + 4 + length
            return
        dtype = self._dtype(path, name)
        self._align(dtype.itemsize)
        if self._needed(path):
            self.out[path] = self._take(dtype)
        self.rel = self.rel + dtype.itemsize

    def _array(self, path: str, sub: Any, count: int) -> None:
        if sub[0] != Nodetype.BASE or sub[1][0] == "string":
            raise BagTypeError(f"{self.what}: {path}: arrays of strings or messages are not "
                               "decoded column-wise")
        dtype = self._dtype(path, sub[1][0])
        self._align(dtype.itemsize)
        if self._needed(path):
            self.out[path] = self._take(dtype, count)
        self.rel = self.rel + dtype.itemsize * count

    def _sequence(self, path: str, sub: Any) -> None:
        if sub[0] != Nodetype.BASE or sub[1][0] == "string":
            raise BagTypeError(f"{self.what}: {path}: sequences of strings or messages are not "
                               "decoded column-wise")
        dtype = self._dtype(path, sub[1][0])
        self._align(4)
        count = self._take(_UINT32).astype(np.int64)
        self.rel = self.rel + 4
        self._align(dtype.itemsize, where=count > 0)
        at = self.origin + self.rel
        if np.any(at + count * dtype.itemsize > self.end):
            raise BagError(f"{self.what}: {path}: a sequence runs past its message")
        if self._needed(path):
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

    def _dtype(self, path: str, name: str) -> np.dtype[Any]:
        try:
            return _DTYPES[name]
        except KeyError as error:
            raise BagTypeError(f"{self.what}: {path}: type {name} is not decoded "
                               "column-wise") from error
