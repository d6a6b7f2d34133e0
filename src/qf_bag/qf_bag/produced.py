"""The topics a composed process records itself, into its part of the run's bag.

A container hands odometry and control between its plants and agents in the
process (:mod:`qf_ros.handoff`); :class:`ProducedTopics` writes those
messages, as the serialized bytes they were published as, to the process's
part (:class:`qf_bag.writer.PartWriter`), which :func:`qf_bag.join.join_bag`
joins into the bag at the end of the run.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from rclpy.publisher import Publisher

from .conversions import bag_qos
from .typestore import qf_typestore
from .writer import PartWriter


def type_name(msg_type: Any) -> str:
    """``pkg/msg/Type`` of an rclpy message class."""
    return f"{msg_type.__module__.split('.')[0]}/msg/{msg_type.__name__}"


class ProducedTopics:
    """``topics`` of a process, recorded in its own part of the bag at ``bag``.

    :param bag: the run's bag folder.
    :param part: the part's name (the process's label).
    :param topics: the topics this process records.
    """

    def __init__(self, bag: Path, part: str, topics: Iterable[str],
                 log: Callable[[str], None] = print) -> None:
        self.topics = frozenset(topics)
        self.writer = PartWriter(bag, part, qf_typestore())
        self.failure: OSError | None = None  #: why recording stopped (a full disk), if it did
        self._log = log

    def open(self, publisher: Publisher) -> bool:
        if publisher.topic_name not in self.topics:
            return False
        self.writer.add_topic(publisher.topic_name, type_name(publisher.msg_type),
                              (bag_qos(publisher.qos_profile),))
        return True

    def records(self, topic: str) -> bool:
        return topic in self.topics

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Record one message; a write that fails (a full disk) ends the recording,
        never the flight: recording is not flight-critical."""
        if self.failure is not None or not self.writer.has_topic(topic):
            return  # stopped, or not registered with its publisher yet (:meth:`open`)
        try:
            self.writer.write(topic, log_time_ns, data)
        except OSError as error:
            self._stop(error)

    def _stop(self, error: OSError) -> None:
        """End the part where it is: finished in its reserve, readable up to its last
        whole chunk (:meth:`qf_bag.writer.TopicWriter.stop`)."""
        self.failure = error
        try:
            self.writer.stop(error)
            closed = "closed"
        except OSError as again:  # not even room for its end: the join recovers it
            closed = f"left cut short after its last whole chunk ({again})"
        messages, size = self.writer.kept
        self._log(f"recording of {self.writer.file.name} stopped: {error}; {messages} messages "
                  f"({size} bytes) kept, {closed}; the flight goes on")

    def close(self) -> None:
        if self.failure is not None:
            return  # ended by :meth:`_stop`
        try:
            self.writer.close()
        except OSError as error:  # the part stays cut short: the join recovers it
            self._stop(error)
