"""Write serialized ROS 2 messages to a rosbag2 bag with MCAP storage, crash-safe.

Messages are written as they arrived (CDR bytes, no re-encoding); every topic's
type definition is embedded so ``ros2 bag info``, Foxglove, ``rosbags`` and
``mcap`` read the bag without qf_interfaces installed.

What a crash costs. MCAP groups messages in chunks; a chunk reaches the file only
when it is finished, and the summary and index only when the file is closed. A
writer killed mid-run (``kill -9``, power loss) leaves the finished chunks and no
summary; :mod:`qf_bag.recovery` rebuilds such a file. What it cannot rebuild is
the chunk still in memory, so a chunk is finished, written and forced to disk
(``fsync``) once its messages span :attr:`ChunkPolicy.period_ns` of recorder time
or hold :attr:`ChunkPolicy.max_bytes`, whichever comes first: a crash loses at most
that much of the recording. (rosbags' own MCAP writer closes a chunk at a fixed
1 MiB and never flushes it, several seconds of a run; so this writer is built on
the ``mcap`` library's, which takes a chunk size and flushes on request.)

Splits. A writer appending to an existing bag folder writes its next split
(:func:`qf_bag.splits.next_split`), as rosbag2 names them; on close,
:func:`qf_bag.recovery.recover_bag` rebuilds earlier splits cut short and writes
``metadata.yaml`` over all of them.
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path
from types import TracebackType

import yaml
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from rosbags.interfaces import Qos
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.typesys.store import Typestore

from .errors import BagExistsError, BagTypeError
from .metadata import QOS_KEY, TYPE_HASH_KEY
from .recovery import BagReport, recover_bag
from .splits import check_not_in_use, lock_split, next_split, split_path

PROFILE = "ros2"
"""MCAP profile of rosbag2 files."""
MESSAGE_ENCODING = "cdr"
IDL_MARKER = "=" * 80 + "\nIDL: "
"""Start of a definition in IDL rather than ``.msg`` text (rosbag2's convention)."""
COMPRESSIONS = {"": CompressionType.NONE, "zstd": CompressionType.ZSTD,
                "lz4": CompressionType.LZ4}
"""Chunk compressions by their MCAP name."""
MESSAGE_RECORD_OVERHEAD = 31
"""Bytes of an MCAP message record besides the data: opcode, length, ids and stamps."""


@dataclass(frozen=True)
class ChunkPolicy:
    """When a chunk is finished and forced to disk, and how it is compressed.

    :ivar period_ns: longest span of recorder time in one chunk [ns]; also the most a
        crash loses.
    :ivar max_bytes: largest uncompressed chunk [bytes].
    :ivar compression: ``"zstd"``, ``"lz4"`` or ``""`` (none).
    :ivar sync: ``fsync`` each finished chunk, so a power loss costs no more than a
        crash; off only where durability does not matter (tests, scratch bags).
    """

    period_ns: int = 500_000_000
    max_bytes: int = 1 << 20
    compression: str = "zstd"
    sync: bool = True

    def __post_init__(self) -> None:
        if self.period_ns <= 0 or self.max_bytes <= 0:
            raise ValueError(
                f"chunk policy: expected a positive period and size, found "
                f"{self.period_ns} ns and {self.max_bytes} bytes"
            )
        if self.compression not in COMPRESSIONS:
            raise ValueError(
                f"chunk policy: expected compression one of {sorted(COMPRESSIONS)}, "
                f"found {self.compression!r}"
            )


class BagWriter:
    """A rosbag2/MCAP bag open for writing; a context manager that always closes.

    :param path: bag folder; created, and it must not exist, unless ``append``.
    :param typestore: definitions of every type that will be written.
    :param append: write the next split of the existing bag folder ``path`` (a new
        folder when there is none), as a recorder restarted into its run does.
    :param policy: chunking, compression and durability of the split.
    :raises BagExistsError: when ``path`` exists and ``append`` is not set.
    :raises BagInUseError: when another writer is recording into ``path``.
    """

    def __init__(
        self,
        path: Path,
        typestore: Typestore,
        *,
        append: bool = False,
        policy: ChunkPolicy | None = None,
    ) -> None:
        if path.exists() and not append:
            raise BagExistsError(f"{path} exists already; a recording never overwrites a bag")
        if path.exists():
            check_not_in_use(path)
        path.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.split = split_path(path, next_split(path))
        self.policy = policy or ChunkPolicy()
        self.message_count = 0
        self.report: BagReport | None = None
        self._typestore = typestore
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._chunk_start_ns: int | None = None
        self._chunk_bytes = 0
        try:
            self._stream: io.BufferedWriter | None = self.split.open("xb")
        except FileExistsError as error:
            raise BagExistsError(f"{self.split} exists already") from error
        try:
            lock_split(self._stream)
            self._mcap = McapWriter(
                self._stream,
                chunk_size=2**62,  # chunks are finished by the policy, in write()
                compression=COMPRESSIONS[self.policy.compression],
            )
            self._mcap.start(profile=PROFILE, library=f"qf_bag (mcap {version('mcap')})")
            self._sync_folder()
        except BaseException:
            self._stream.close()
            self.split.unlink()  # nothing recorded in it yet
            raise

    def add_topic(self, topic: str, msgtype: str, qos: tuple[Qos, ...] = ()) -> None:
        """Register ``topic`` of ROS type ``msgtype`` (``pkg/msg/Type``) once.

        :raises BagTypeError: when the type has no definition in the typestore.
        """
        if topic in self._channels:
            return
        if msgtype not in self._typestore.fielddefs:
            raise BagTypeError(f"{topic}: no definition for type {msgtype}")
        if msgtype not in self._schemas:
            msgdef, _ = self._typestore.generate_msgdef(msgtype, ros_version=2)
            encoding = "ros2idl" if msgdef.startswith(IDL_MARKER) else "ros2msg"
            self._schemas[msgtype] = self._mcap.register_schema(
                msgtype, encoding, msgdef.encode()
            )
        qos_text = yaml.safe_dump(dump_qos_v9(list(qos)), default_flow_style=False).strip()
        self._channels[topic] = self._mcap.register_channel(
            topic,
            MESSAGE_ENCODING,
            self._schemas[msgtype],
            {QOS_KEY: qos_text, TYPE_HASH_KEY: self._typestore.hash_rihs01(msgtype)},
        )

    def has_topic(self, topic: str) -> bool:
        return topic in self._channels

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Append one serialized message received at ``timestamp_ns`` [ns, recorder clock].

        Finishes the chunk, and forces it to disk, when the policy says so.
        """
        self._mcap.add_message(self._channels[topic], timestamp_ns, data, timestamp_ns)
        self.message_count += 1
        if self._chunk_start_ns is None:
            self._chunk_start_ns = timestamp_ns
        self._chunk_bytes += len(data) + MESSAGE_RECORD_OVERHEAD
        if (timestamp_ns - self._chunk_start_ns >= self.policy.period_ns
                or self._chunk_bytes >= self.policy.max_bytes):
            self.flush()

    def flush(self) -> None:
        """Finish the chunk in progress and force it to disk (``fsync`` per the policy)."""
        if self._stream is None:
            return
        self._mcap.flush()
        if self.policy.sync:
            os.fsync(self._stream.fileno())
        self._chunk_start_ns = None
        self._chunk_bytes = 0

    def close(self) -> BagReport | None:
        """Finish the split (summary, index), then the folder: ``metadata.yaml`` over
        every split, earlier splits cut short rebuilt first. Safe to call twice.

        :return: what :func:`qf_bag.recovery.recover_bag` found and did.
        """
        if self._stream is None:
            return self.report
        stream, self._stream = self._stream, None
        try:
            self._mcap.finish()
            stream.flush()
            os.fsync(stream.fileno())
        finally:
            stream.close()  # releases the lock
        self.report = recover_bag(self.path)
        return self.report

    def _sync_folder(self) -> None:
        """Make the new split's name durable too (its folder entry)."""
        if not self.policy.sync:
            return
        folder = os.open(self.path, os.O_RDONLY)
        try:
            os.fsync(folder)
        finally:
            os.close(folder)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()
