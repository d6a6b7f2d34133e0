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

A full disk. Each writer keeps room on the file system to finish its file: a
reserve file beside it (:class:`Reserve`, ``.<file>.reserve``), allocated when the
file is opened and grown as the summary that closing writes grows (twice
:meth:`TopicWriter.room_needed`). A write that fails for want of room (ENOSPC,
EDQUOT) is taken back by :meth:`TopicWriter.stop`: the file is cut back to its last
whole record (the chunk that did not fit is lost), the reserve is given back to the
file system, and the file is finished in its room, so it stays complete and readable
up to there; a Metadata record :data:`STOPPED_RECORD` says why it ends early. Files
are written without a user-space buffer (:class:`WholeWrites`): a failed write
leaves nothing behind that a later flush could put at the wrong place. A file that
cannot be opened with its reserve raises :class:`~qf_bag.errors.DiskFullError`.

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

from .errors import BagExistsError, BagTypeError, DiskFullError, is_disk_full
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
    reserve_path,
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
STOPPED_RECORD = "qf_bag.stopped"
"""Metadata record of a file whose writer stopped early (:meth:`TopicWriter.stop`); keys
``reason`` (the error), ``messages`` (kept), ``end_ns`` (the last kept log time)."""

class WholeWrites(io.FileIO):
    """A file written without a user-space buffer, each write whole or raising.

    ``FileIO.write`` may write part of its bytes (a disk filling up); this one writes
    the rest until all are written, so a write that fails has left at most a tail that
    :meth:`TopicWriter.stop` cuts off.
    """

    def write(self, data: bytes | bytearray | memoryview) -> int:  # type: ignore[override]
        view = memoryview(data).cast("B")
        while view:
            written = super().write(view)
            if written is None:  # only for non-blocking files, which these are not
                raise BlockingIOError("write would block")
            view = view[written:]
        return len(data)


class Reserve:
    """Room kept on the file system for finishing one file when the disk fills.

    :param path: the reserve file (:func:`reserve_path`).
    :param size: bytes to allocate now (0: none).
    :raises OSError: when they cannot be allocated (ENOSPC: no room).
    """

    def __init__(self, path: Path, size: int) -> None:
        self.path = path
        self.size = 0
        if size > 0:
            self.grow(size)

    def grow(self, size: int) -> None:
        """Allocate ``size`` bytes in all [bytes] (``posix_fallocate``: real blocks)."""
        descriptor = os.open(self.path, os.O_CREAT | os.O_WRONLY, 0o644)
        try:
            os.posix_fallocate(descriptor, 0, size)
        finally:
            os.close(descriptor)
        self.size = size

    def release(self) -> None:
        """Give the room back to the file system. Safe to call twice."""
        self.path.unlink(missing_ok=True)
        self.size = 0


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
    :ivar reserve_bytes: room kept from the start to finish the file on a full disk
        [bytes]; it grows with the file's summary; 0: none (scratch bags).
    """

    period_ns: int = 500_000_000
    max_bytes: int = 1 << 20
    compression: str = "zstd"
    sync: bool = True
    background_sync: bool = False
    reserve_bytes: int = 128 << 10

    def __post_init__(self) -> None:
        if self.reserve_bytes < 0:
            raise ValueError(f"chunk policy: expected a reserve >= 0 bytes, found "
                             f"{self.reserve_bytes}")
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
    :raises DiskFullError: when there is no room for the file and its reserve.
    """

    def __init__(self, file: Path, stream: WholeWrites, typestore: Typestore,
                 policy: ChunkPolicy, ids: IdSource, library: str) -> None:
        self.file = file
        self.policy = policy
        self.message_count = 0
        self.failure: OSError | None = None  #: why :meth:`stop` ended the file early
        self._typestore = typestore
        self._ids = ids
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._period_ns, self._max_bytes = policy.period_ns, policy.max_bytes
        self._stream: WholeWrites | None = stream
        self._syncer: ThreadPoolExecutor | None = None
        self._synced: Future[None] | None = None
        self._reserve = Reserve(reserve_path(file), 0)
        try:
            lock_split(stream)
            self._out = McapOut(stream, profile=PROFILE, library=library,
                                compression=policy.compression)
            if policy.reserve_bytes:
                self._reserve.grow(policy.reserve_bytes)
            if policy.sync:
                sync_folder(file.parent)  # the new file's name is durable too
        except BaseException as error:
            stream.close()
            file.unlink()  # nothing recorded in it yet
            self._reserve.release()
            if is_disk_full(error):
                raise DiskFullError(
                    error.errno, f"{file.parent}: no room to record {file.name} "  # type: ignore[attr-defined]
                    f"({error}; it needs {policy.reserve_bytes >> 10} KiB to start)") from error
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
        :raises OSError: when the chunk cannot be written (ENOSPC: :meth:`stop`).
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
        if wrote and self._reserve.size and 2 * self.room_needed() > self._reserve.size:
            self._reserve.grow(4 * self.room_needed())  # a summary that outgrew half of it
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

    def room_needed(self) -> int:
        """What closing writes, at most, after the data written so far [bytes]."""
        return self._out.summary_bound()

    @property
    def kept(self) -> tuple[int, int]:
        """(messages, bytes) in the file as written so far; the chunk in progress not
        counted."""
        return self._out.message_count, self._out.position

    @property
    def end_ns(self) -> int | None:
        """Log time of the last message written [ns]; None before the first chunk."""
        return self._out.end_ns if self._out.message_count else None

    def stop(self, error: OSError) -> None:
        """End the file early after ``error`` (a write that found the disk full): cut it
        back to its last whole record, give the reserve back and finish it there, with
        :data:`STOPPED_RECORD`. Without room even then, it stays cut after its last
        whole chunk, for :mod:`qf_bag.recovery`. Safe to call twice.

        :raises OSError: when even the file's end could not be written (it is closed).
        """
        if self._stream is None:
            return
        self.failure = error
        self._out.drop_chunk()  # what did not fit is lost
        self._cut_back(self._stream, self._out.position)
        self._out.metadata(STOPPED_RECORD, {"reason": str(error),
                                            "messages": str(self._out.message_count),
                                            "end_ns": str(self.end_ns or 0)})
        self.close()

    def close(self) -> object:
        """Finish the file (summary, index) and force it to disk. Safe to call twice.

        The reserve is given back first: it is the room to finish in. On a full disk the
        file is cut back to its last whole record, and the error raised.
        """
        if self._stream is None:
            return None
        stream, self._stream = self._stream, None
        whole = self._out.position
        self._reserve.release()
        try:
            if self._syncer is not None:
                self._syncer.shutdown(wait=True)  # before the descriptor goes
            self._out.finish()
            os.fsync(stream.fileno())
        except OSError as error:
            if is_disk_full(error):
                self._cut_back(stream, whole)
            raise
        finally:
            stream.close()  # releases the lock
        if self._synced is not None:
            self._synced.result()
        return None

    @staticmethod
    def _cut_back(stream: WholeWrites, size: int) -> None:
        """Drop what a failed write left after ``size`` bytes, and write on from there."""
        os.ftruncate(stream.fileno(), size)
        stream.seek(size)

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
            stream = WholeWrites(self.split, "xb")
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

    def room_needed(self) -> int:
        """The split's summary and ``metadata.yaml`` (about 1 KiB a topic) [bytes]."""
        return super().room_needed() + 4096 + 1024 * len(self._channels)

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
                stream = WholeWrites(file, "xb")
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
