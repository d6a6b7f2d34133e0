"""The local hand-off: a message published in a process goes straight to its subscriptions there.

rclpy has no intra-process path: a message published by one node of a composed
process (:mod:`qf_bringup.container`) reaches a subscription of another node of
the same process through DDS, serialised, pushed to every matched reader (the
recorder's process too) and taken again, about 55 µs to publish and 100 µs to
take in the same process (docs/performance.md). rclcpp's answer, copied here as
an idea, is a registry of the process's subscriptions: :class:`ProcessHandoff`
keeps one per process, and a publisher of a node of that process
(:class:`HandoffPublisher`)

- hands each message to the process's subscriptions of its topic, queued and
  run by the executor right after the callback that published it, in the
  order it was published (:meth:`ProcessHandoff.drain`), so lockstep stays
  deterministic;
- publishes it to DDS instead, whole, while a reader outside the process is
  matched (``ros2 topic echo``, a node of another process, the recorder): the
  process's own subscriptions then take it from DDS like any other message, so
  a message is never delivered twice. The count of outside readers is
  cached, read again every :data:`RECOUNT_PERIOD` seconds (wall), not at each
  publish;
- gives its serialized bytes to the process's recording
  (:class:`TopicRecording`) when the topic is recorded where it is produced.
  What reaches such a topic by DDS instead (a publisher outside the process, or
  this process's own while an outside reader is matched) is recorded by the
  topic's first subscription in the process as it takes it, so the part holds
  what a recorder of its own would have held.

A subscription that only the hand-off can reach (no publisher outside the
process, and every publisher of its topic here handing over locally) is left
out of the executor's wait (:attr:`ProcessHandoff.quiet`): ``rcl_wait`` costs
grow with every entity it waits on. Within :data:`RECOUNT_PERIOD` of an outside
publisher appearing it is waited on again, and what came meanwhile waits in
its queue.

The graph is unchanged: every node keeps its publishers and subscriptions, so
``ros2 topic info`` counts them and ``ros2 topic echo`` sees every message of
a topic as soon as it has matched. Messages published as serialized bytes
(the hot topics, :mod:`qf_ros.cdr`) are handed over as bytes to raw
subscriptions; a subscription that wants the other form gets it converted
(rclpy's serializer: slow, and only for mixed uses such as a foreign tool's
node composed in).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, Final, Protocol

from rclpy.publisher import Publisher
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.subscription import Subscription

RECOUNT_PERIOD: Final = 0.25
"""[s; wall] between two readings of each publisher's matched readers."""
NOT_HANDED: Final = frozenset({"/rosout", "/parameter_events", "/clock"})
"""Topics rclpy itself publishes or takes: always DDS."""


class TopicRecording(Protocol):
    """Where a process records the topics it produces (:class:`qf_bag.produced.ProducedTopics`)."""

    def open(self, publisher: Publisher) -> bool:
        """Whether ``publisher``'s topic is recorded here (and so not by the run's
        recorder); if so, the topic is registered with the publisher's type and QoS."""
        ...

    def records(self, topic: str) -> bool:
        """Whether ``topic`` is recorded here."""
        ...

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Append one serialized message, received at ``log_time_ns`` [ns; node clock]."""
        ...


@dataclass
class _Reader:
    """One subscription of the process, as the hand-off delivers to it."""

    subscription: Subscription
    callback: Callable[[Any], None]
    msg_type: Any
    raw: bool
    owner: object


@dataclass
class _Topic:
    readers: list[_Reader] = field(default_factory=list)
    recording_reader: Subscription | None = None  #: records what arrives by DDS


def _recording_on_receipt(recording: TopicRecording, topic: str,
                          callback: Callable[[Any], None], raw: bool,
                          owner: object) -> Callable[[Any], None]:
    """``callback``, after writing what the subscription took from DDS to ``recording``."""
    clock = owner.get_clock() if hasattr(owner, "get_clock") else None

    def on_message(message: Any) -> None:
        data = message if raw else serialize_message(message)
        recording.write(topic, clock.now().nanoseconds if clock is not None else 0, data)
        callback(message)
    return on_message


class ProcessHandoff:
    """The registry of a process's subscriptions, and the queue of what is handed to them.

    :param recording: the topics recorded in this process, or None.
    :param clock: wall time [s] for the recount period (tests give their own).
    """

    def __init__(self, recording: TopicRecording | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.recording = recording
        self._topics: dict[str, _Topic] = {}
        self._publishers: list[HandoffPublisher] = []
        self._queue: deque[tuple[_Reader, Any]] = deque()
        self._clock = clock
        self._counted_at = -RECOUNT_PERIOD
        self.quiet: frozenset[int] = frozenset()
        """Subscriptions (handle pointers) an executor need not wait on: only the
        hand-off reaches them (:meth:`recount`)."""
        self.version = 0  #: changes when :attr:`quiet` does
        self.handed = 0  #: messages handed over locally
        self.sent = 0  #: messages published to DDS by hand-off publishers

    # -- the registry ---------------------------------------------------------
    def add_subscription(self, owner: object, subscription: Subscription,
                         callback: Callable[[Any], None], msg_type: Any, raw: bool) -> None:
        """Hand ``subscription`` (of node ``owner``) every local message of its topic."""
        if subscription.topic_name in NOT_HANDED:
            return
        topic = self._topics.setdefault(subscription.topic_name, _Topic())
        topic.readers.append(_Reader(subscription, callback, msg_type, raw, owner))
        self._counted_at = -RECOUNT_PERIOD  # recount at the next occasion
        if (topic.recording_reader is None and self.recording is not None
                and self.recording.records(subscription.topic_name)):
            # what reaches the topic over DDS (an outside publisher, or this process's
            # own while an outside reader is matched) is recorded as it is received
            topic.recording_reader = subscription
            subscription.callback = _recording_on_receipt(
                self.recording, subscription.topic_name, callback, raw, owner)

    def remove_subscription(self, subscription: Subscription) -> None:
        topic = self._topics.get(subscription.topic_name)
        if topic is not None:
            topic.readers = [r for r in topic.readers if r.subscription is not subscription]

    def wrap(self, owner: object, publisher: Publisher) -> Publisher:
        """``publisher`` of node ``owner``, publishing through the hand-off.

        Topics rclpy publishes itself (:data:`NOT_HANDED`) keep the plain publisher.
        """
        if publisher.topic_name in NOT_HANDED:
            return publisher
        wrapped = HandoffPublisher(self, publisher, owner)
        self._publishers.append(wrapped)
        self._counted_at = -RECOUNT_PERIOD
        return wrapped  # type: ignore[return-value]  # quacks like a Publisher

    def remove_publisher(self, publisher: Publisher) -> None:
        self._publishers = [p for p in self._publishers if p.plain is not publisher]

    def forget(self, owner: object) -> None:
        """Node ``owner`` is destroyed: its subscriptions and publishers leave the registry."""
        for topic in self._topics.values():
            topic.readers = [r for r in topic.readers if r.owner is not owner]
        self._publishers = [p for p in self._publishers if p.owner is not owner]
        self._queue = deque(item for item in self._queue if item[0].owner is not owner)

    def records_on_receipt(self, topic: str) -> bool:
        """Whether what reaches ``topic`` by DDS is recorded by a subscription here."""
        entry = self._topics.get(topic)
        return entry is not None and entry.recording_reader is not None

    def local_readers(self, topic: str) -> int:
        entry = self._topics.get(topic)
        return 0 if entry is None else len(entry.readers)

    # -- delivery ---------------------------------------------------------------
    def deliver(self, topic: str, message: Any) -> None:
        """Queue ``message`` (an object or its serialized bytes) for the topic's readers."""
        entry = self._topics.get(topic)
        if entry is None:
            return
        for reader in entry.readers:
            self._queue.append((reader, message))

    def drain(self) -> int:
        """Run every queued delivery, in order, including those its callbacks queue.

        The executor calls it after each callback it runs.

        :return: how many deliveries ran.
        """
        ran = 0
        queue = self._queue
        while queue:
            reader, message = queue.popleft()
            reader.callback(_as_reader_wants(reader, message))
            ran += 1
        self.handed += ran
        return ran

    def recount(self, force: bool = False) -> None:
        """Read every publisher's outside readers, at most every :data:`RECOUNT_PERIOD`."""
        now = self._clock()
        if not force and now - self._counted_at < RECOUNT_PERIOD:
            return
        self._counted_at = now
        for publisher in self._publishers:
            publisher.recount()
        quiet = frozenset(self._quiet_subscriptions())
        if quiet != self.quiet:
            self.quiet = quiet
            self.version += 1

    def _quiet_subscriptions(self) -> Iterator[int]:
        """Handles (pointers) of subscriptions that nothing can reach by DDS now: no
        publisher outside the process, and every publisher here hands over locally."""
        local: dict[str, list[HandoffPublisher]] = {}
        for publisher in self._publishers:
            local.setdefault(publisher.topic, []).append(publisher)
        for topic, entry in self._topics.items():
            publishers = local.get(topic, [])
            if any(p.outside_readers for p in publishers):
                continue
            for reader in entry.readers:
                if reader.subscription.get_publisher_count() <= len(publishers):
                    yield reader.subscription.handle.pointer


class HandoffPublisher:
    """A node's publisher whose messages go to the process's readers, and to DDS when
    a reader outside the process is matched. Everything else is the rclpy publisher's."""

    def __init__(self, handoff: ProcessHandoff, publisher: Publisher, owner: object) -> None:
        self._handoff = handoff
        self._publisher = publisher
        self.plain = publisher  #: the rclpy publisher
        self.owner = owner
        self.topic = publisher.topic_name
        self._outside = 0
        clock = getattr(owner, "get_clock", None)
        self._clock = clock() if callable(clock) else None
        recording = handoff.recording
        self._recording = (recording if recording is not None and recording.open(publisher)
                           else None)

    @property
    def outside_readers(self) -> int:
        """Readers outside the process matched at the last count."""
        return self._outside

    def recount(self) -> None:
        matched = self._publisher.get_subscription_count()
        self._outside = max(0, matched - self._handoff.local_readers(self.topic))

    def publish(self, msg: Any) -> None:
        if self._outside:
            self._publisher.publish(msg)  # the process's readers take it from DDS too
            self._handoff.sent += 1
            if self._handoff.records_on_receipt(self.topic):
                return  # recorded where it is received, as an outside publisher's is
        else:
            self._handoff.deliver(self.topic, msg)
        if self._recording is not None:
            data = msg if isinstance(msg, bytes) else serialize_message(msg)
            stamp = self._clock.now().nanoseconds if self._clock is not None else 0
            self._recording.write(self.topic, stamp, data)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._publisher, name)


def _as_reader_wants(reader: _Reader, message: Any) -> Any:
    if isinstance(message, bytes):
        return message if reader.raw else deserialize_message(message, reader.msg_type)
    return serialize_message(message) if reader.raw else message
