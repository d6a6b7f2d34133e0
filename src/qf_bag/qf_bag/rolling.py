"""The recorder's bag in splits of bounded duration (rosbag2's ``--max-bag-duration``).

A split is one MCAP file of the bag folder (:class:`qf_bag.writer.BagWriter`). A
writer holds what its summary will need until it closes (a chunk index per chunk),
and a file of hours is one file to lose or to copy; so the recorder closes its split
once it spans ``max_duration_ns`` of log time and goes on in the next one, with the
same topics. Closing a split writes ``metadata.yaml`` over every split so far
(:meth:`BagWriter.close`), so the bag reads at every split boundary; the run's end
joins them with the producing processes' parts (:mod:`qf_bag.join`).
"""

from __future__ import annotations

from pathlib import Path

from rosbags.interfaces import Qos
from rosbags.typesys.store import Typestore

from .writer import BagWriter, ChunkPolicy

__all__ = ["RollingBag"]


class RollingBag:
    """A bag folder recorded split by split, each at most ``max_duration_ns`` long.

    :param path: the bag folder (see :class:`BagWriter`).
    :param typestore: definitions of every type that will be written.
    :param append: the first split is the next of an existing bag (a restart).
    :param max_duration_ns: log time a split spans before the next begins [ns];
        0: one split.
    :param policy: chunking, compression and durability of every split.
    :raises ValueError: when ``max_duration_ns`` is negative.
    """

    def __init__(self, path: Path, typestore: Typestore, *, append: bool = False,
                 max_duration_ns: int = 0, policy: ChunkPolicy | None = None) -> None:
        if max_duration_ns < 0:
            raise ValueError(f"split duration: expected >= 0 ns, found {max_duration_ns}")
        self.path = path
        self._typestore, self._policy, self._max_ns = typestore, policy, max_duration_ns
        self.writer = BagWriter(path, typestore, append=append, policy=policy)
        self.splits = 1
        """Splits this bag has opened (the restarts' earlier splits not counted)."""
        self._topics: dict[str, tuple[str, tuple[Qos, ...]]] = {}
        self._start_ns: int | None = None
        self._closed_messages = 0

    @property
    def message_count(self) -> int:
        """Messages written into every split this object opened."""
        return self._closed_messages + self.writer.message_count

    def add_topic(self, topic: str, msgtype: str, qos: tuple[Qos, ...] = ()) -> None:
        """Register ``topic`` (see :meth:`BagWriter.add_topic`), in every later split too."""
        self.writer.add_topic(topic, msgtype, qos)
        self._topics[topic] = (msgtype, qos)

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Append one message; the split is closed first when it spans the duration.

        :raises OSError: when it cannot be written, or the next split opened (a full
            disk: :meth:`BagWriter.stop` the writer, :attr:`writer`).
        """
        if self._start_ns is None:
            self._start_ns = log_time_ns
        elif self._max_ns and log_time_ns - self._start_ns >= self._max_ns:
            self._next_split(log_time_ns)
        self.writer.write(topic, log_time_ns, data)

    def _next_split(self, start_ns: int) -> None:
        self.writer.close()
        following = BagWriter(self.path, self._typestore, append=True, policy=self._policy)
        # counted once the next split is open: a full disk leaves the closed one in place
        self._closed_messages += self.writer.message_count
        self.writer = following
        for topic, (msgtype, qos) in self._topics.items():
            self.writer.add_topic(topic, msgtype, qos)
        self._start_ns = start_ns
        self.splits += 1

    def close(self) -> None:
        """Close the split in progress (and write the folder's metadata). Safe twice."""
        self.writer.close()
