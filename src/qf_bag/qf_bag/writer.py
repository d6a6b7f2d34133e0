"""Write serialized ROS 2 messages into a run's bag with MCAP storage, crash-safe.

Messages are written as they arrived (CDR bytes, no re-encoding); every topic's
type definition is embedded so ``ros2 bag info``, Foxglove, ``rosbags`` and
``mcap`` read the bag without qf_interfaces installed.

Who writes. The recorder writes the run's slow topics into a split of the bag
folder, ``<bag>/<bag>_<k>.mcap`` (:class:`BagWriter`); a process that produces
fast topics (a container of plants and agents) writes those itself into its part,
``<bag>/parts/<name>_<k>.mcap`` (:class:`PartWriter`), so they need not cross DDS
to the recorder. Both are one implementation, :class:`TopicWriter`, configured by
where its file goes, which ids it numbers with (:mod:`qf_bag.splits`) and what
closing does: a split writes ``metadata.yaml``; a part is only finished, and
:func:`qf_bag.join.join_bag` joins the splits and parts at the end of the run.

What a crash costs. MCAP groups messages in chunks; a chunk reaches the file only
when it is finished, and the summary and index only when the file is closed. A
writer killed mid-run (``kill -9``, power loss) leaves the finished chunks and no
summary; :mod:`qf_bag.recovery` rebuilds such a file. What it cannot rebuild is
the chunk still in memory, so a chunk is finished, written and forced to disk
(``fsync``) once its messages span :attr:`ChunkPolicy.period_ns` of log time
or hold :attr:`ChunkPolicy.max_bytes`, whichever comes first: a crash loses at most
that much of the recording. The check runs in :meth:`TopicWriter.write`; a writer
whose topics fall silent keeps its last chunk in memory until the next message,
:meth:`TopicWriter.flush` or :meth:`TopicWriter.close`. (rosbags' own MCAP writer
closes a chunk at a fixed 1 MiB and never flushes it, several seconds of a run.)

Cost per message: :meth:`TopicWriter.write` packs the record into the chunk's
buffer (:class:`qf_bag.mcap_write.McapOut`); compression and the write happen once
per chunk, in the call that finishes it, and so does the ``fsync`` unless the
policy has it done by a worker thread (:attr:`ChunkPolicy.background_sync`, a
part's default: the producing process's step then never waits for the disk).
Not thread-safe: one thread writes.

Splits. A writer appending to an existing bag folder writes its next split
(:func:`qf_bag.splits.next_split`), as rosbag2 names them; on close,
:func:`qf_bag.recovery.recover_bag` rebuilds earlier splits cut short and writes
``metadata.yaml`` over all of them.
"""

from __future__ import annotations

import io
import os
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import yaml
from mcap.records import Channel, Schema
from rosbags.interfaces import Qos
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.typesys.store import Typestore

from .errors import BagExistsError, BagTypeError
from .mcap_write import COMPRESSIONS, McapOut
from .metadata import QOS_KEY, TYPE_HASH_KEY
from .recovery import BagReport, recover_bag
from .splits import (
    check_not_in_use,
    check_part_name,
    claim_ids,
    holds_only_parts,
    lock_split,
    next_part,
    next_split,
    part_path,
    parts_folder,
    split_ids,
    split_path,
    sync_folder,
)

PROFILE = "ros2"
"""MCAP profile of rosbag2 files."""
MESSAGE_ENCODING = "cdr"
IDL_MARKER = "=" * 80 + "\nIDL: "
"""Start of a definition in IDL rather than ``.msg`` text (rosbag2's convention)."""
LIBRARY = "qf_bag.writer"
"""The Header's library of the files written here (a part adds its name)."""


@dataclass(frozen=True)
class ChunkPolicy:
    """When a chunk is finished and forced to disk, and how it is compressed.

    :ivar period_ns: longest span of log time in one chunk [ns]; also the most a
        crash loses.
    :ivar max_bytes: largest uncompressed chunk [bytes].
    :ivar compression: ``"zstd"``, ``"lz4"`` or ``""`` (none).
    :ivar sync: ``fsync`` each finished chunk, so a power loss costs no more than a
        crash; off only where durability does not matter (tests, scratch bags).
    :ivar background_sync: ``fsync`` in a worker thread, so the writing thread does
        not wait for the disk (about 5 ms a chunk). A killed process still loses only
        the chunk in memory, the kernel holding every chunk written; a power loss
        may cost the chunk before it too.
    """

    period_ns: int = 500_000_000
    max_bytes: int = 1 << 20
    compression: str = "zstd"
    sync: bool = True
    background_sync: bool = False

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


PART_POLICY = ChunkPolicy(background_sync=True)
"""A part's default: the recorder's chunks, synced without stalling the process's step."""


class IdSource:
    """The schema and channel ids of one writer: its own range, then more as claimed.

    :param first: the ids the writer starts with.
    :param more: claims a further range when ``first`` is used up.
    """

    def __init__(self, first: range, more: Callable[[], range]) -> None:
        self._ids = iter(first)
        self._more = more

    def take(self) -> int:
        for _ in range(2):
            for value in self._ids:
                return value
            self._ids = iter(self._more())
        raise BagTypeError("no schema or channel ids left for this writer")


class TopicWriter:
    """One MCAP file of a run, open for writing by this process: topics registered
    once, messages appended, chunks finished by the policy. A context manager that
    always closes; use :class:`BagWriter` or :class:`PartWriter`.

    :param file: the file, just created (empty) and open in ``stream``.
    :param ids: where its schema and channel ids come from.
    :param library: the MCAP Header's library field.
    :raises BagInUseError: when another writer holds ``file``.
    """

    def __init__(self, file: Path, stream: io.BufferedWriter, typestore: Typestore,
                 policy: ChunkPolicy, ids: IdSource, library: str) -> None:
        self.file = file
        self.policy = policy
        self.message_count = 0
        self._typestore = typestore
        self._ids = ids
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._period_ns, self._max_bytes = policy.period_ns, policy.max_bytes
        self._stream: io.BufferedWriter | None = stream
        self._syncer: ThreadPoolExecutor | None = None
        self._synced: Future[None] | None = None
        try:
            lock_split(stream)
            self._out = McapOut(stream, profile=PROFILE, library=library,
                                compression=policy.compression)
            stream.flush()
            if policy.sync:
                sync_folder(file.parent)  # the new file's name is durable too
        except BaseException:
            stream.close()
            file.unlink()  # nothing recorded in it yet
            raise

    def add_topic(self, topic: str, msgtype: str, qos: tuple[Qos, ...] = ()) -> None:
        """Register ``topic`` of ROS type ``msgtype`` (``pkg/msg/Type``) once.

        :param qos: the publishers' QoS profiles, kept as rosbag2 keeps them.
        :raises BagTypeError: when the type has no definition in the typestore.
        """
        if topic in self._channels:
            return
        if msgtype not in self._typestore.fielddefs:
            raise BagTypeError(f"{topic}: no definition for type {msgtype}")
        if msgtype not in self._schemas:
            msgdef, _ = self._typestore.generate_msgdef(msgtype, ros_version=2)
            encoding = "ros2idl" if msgdef.startswith(IDL_MARKER) else "ros2msg"
            schema_id = self._ids.take()
            self._out.schema(Schema(id=schema_id, name=msgtype, encoding=encoding,
                                    data=msgdef.encode()))
            self._schemas[msgtype] = schema_id
        qos_text = yaml.safe_dump(dump_qos_v9(list(qos)), default_flow_style=False).strip()
        channel_id = self._ids.take()
        self._out.channel(Channel(
            id=channel_id, schema_id=self._schemas[msgtype], topic=topic,
            message_encoding=MESSAGE_ENCODING,
            metadata={QOS_KEY: qos_text, TYPE_HASH_KEY: self._typestore.hash_rihs01(msgtype)}))
        self._channels[topic] = channel_id

    def has_topic(self, topic: str) -> bool:
        return topic in self._channels

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Append one serialized message of ``topic`` logged at ``log_time_ns``
        [ns; the writer's clock: the recorder's, or the producing process's].

        Finishes the chunk, and forces it to disk, when the policy says so.

        :raises KeyError: when ``topic`` was not added.
        """
        out = self._out
        out.message(self._channels[topic], log_time_ns, data)
        self.message_count += 1
        if (log_time_ns - out.chunk_start_ns >= self._period_ns
                or out.chunk_size >= self._max_bytes):
            self.flush()

    def flush(self) -> None:
        """Finish the chunk in progress and force it to disk (``fsync`` per the policy).

        Without a chunk in progress only Python's buffer is written out.
        """
        if self._stream is None:
            return
        wrote = self._out.end_chunk()
        self._stream.flush()
        if not (wrote and self.policy.sync):
            return
        if self.policy.background_sync:
            self._sync_in_background(self._stream.fileno())
        else:
            os.fsync(self._stream.fileno())

    def _sync_in_background(self, descriptor: int) -> None:
        """Have the worker ``fsync``; one waiting in its queue covers this chunk too."""
        last = self._synced
        if last is not None and not last.running() and not last.done():
            return
        if last is not None and last.done():
            last.result()  # an error of the last fsync (EIO) is the writer's
        if self._syncer is None:
            self._syncer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="qf_bag-fsync")
        self._synced = self._syncer.submit(os.fsync, descriptor)

    def close(self) -> object:
        """Finish the file (summary, index) and force it to disk. Safe to call twice."""
        if self._stream is None:
            return None
        stream, self._stream = self._stream, None
        try:
            if self._syncer is not None:
                self._syncer.shutdown(wait=True)  # before the descriptor goes
            self._out.finish()
            stream.flush()
            os.fsync(stream.fileno())
        finally:
            stream.close()  # releases the lock
        if self._synced is not None:
            self._synced.result()
        return None

    def __enter__(self) -> TopicWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()


class BagWriter(TopicWriter):
    """The recorder's split of a rosbag2/MCAP bag folder, open for writing.

    :param path: bag folder; created, and it must not exist (or hold nothing but
        ``parts/``, written by processes that started first), unless ``append``.
    :param typestore: definitions of every type that will be written.
    :param append: write the next split of the existing bag folder ``path`` (a new
        folder when there is none), as a recorder restarted into its run does.
    :param policy: chunking, compression and durability of the split.
    :raises BagExistsError: when ``path`` holds a bag and ``append`` is not set.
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
        if path.exists() and not append and not holds_only_parts(path):
            raise BagExistsError(f"{path} exists already; a recording never overwrites a bag")
        if path.exists():
            check_not_in_use(path)
        path.mkdir(parents=True, exist_ok=True)
        self.path = path
        index = next_split(path)
        self.split = split_path(path, index)
        self.report: BagReport | None = None
        try:
            stream = self.split.open("xb")
        except FileExistsError as error:
            raise BagExistsError(f"{self.split} exists already") from error
        owner = self.split.name
        super().__init__(self.split, stream, typestore, policy or ChunkPolicy(),
                         IdSource(split_ids(index), lambda: claim_ids(path, owner)), LIBRARY)

    def close(self) -> BagReport | None:
        """Finish the split (summary, index), then the folder: ``metadata.yaml`` over
        every split, earlier splits cut short rebuilt first. Safe to call twice.

        :return: what :func:`qf_bag.recovery.recover_bag` found and did.
        """
        if self._stream is None:
            return self.report
        super().close()
        self.report = recover_bag(self.path)
        return self.report

    def __enter__(self) -> BagWriter:
        return self


class PartWriter(TopicWriter):
    """A producing process's part of the run's bag, ``<bag>/parts/<name>_<k>.mcap``.

    The bag folder need not be new, nor exist: the recorder and the parts create it
    in any order. k is the next free index of ``name``, so a restarted process
    writes its next part and the killed one's stays as it was left (the join
    recovers it). On close the part is only finished; :func:`qf_bag.join.join_bag`
    copies it into the bag at the end of the run.

    :param bag_folder: the run's bag folder.
    :param name: the process's name, a plain file name (``container_formation1``).
    :param typestore: definitions of every type that will be written.
    :param policy: chunking, compression and durability of the part;
        :data:`PART_POLICY` by default.
    :raises ValueError: when ``name`` is not a plain file name.
    """

    def __init__(self, bag_folder: Path, name: str, typestore: Typestore, *,
                 policy: ChunkPolicy | None = None) -> None:
        check_part_name(name)
        self.bag = bag_folder
        self.name = name
        policy = policy or PART_POLICY
        folder = parts_folder(bag_folder)
        if not folder.is_dir():
            folder.mkdir(parents=True, exist_ok=True)
            if policy.sync:
                sync_folder(bag_folder)  # the new parts/ is durable too
        while True:
            file = part_path(bag_folder, name, next_part(bag_folder, name))
            try:
                stream = file.open("xb")
                break
            except FileExistsError:
                continue  # the same name started twice at once: take the next index
        owner = file.name
        try:
            first = claim_ids(bag_folder, owner)
        except BaseException:
            stream.close()
            file.unlink()
            raise
        super().__init__(file, stream, typestore, policy,
                         IdSource(first, lambda: claim_ids(bag_folder, owner)),
                         f"{LIBRARY} (part {name})")

    def close(self) -> None:
        """Finish the part (summary, index) and force it to disk. Safe to call twice."""
        super().close()

    def __enter__(self) -> PartWriter:
        return self
