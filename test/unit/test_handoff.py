"""qf_ros.handoff: messages between the nodes of a process, and DDS only for outside readers.

Real rclpy nodes in private ``Context`` objects on a private domain (:data:`DOMAIN_ID`);
a second context is a second DDS participant, so its reader is "outside the process"
as a reader in another process is. Waits are on conditions with timeouts.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

DOMAIN_ID = 107
"""Private ROS domain of the test (run_mission.py picks 1-100)."""
TIMEOUT = 15.0
"""Longest wait for discovery or delivery [s]."""


@pytest.fixture
def contexts() -> Iterator[tuple[Any, Any]]:
    import rclpy
    from rclpy.context import Context

    inside, outside = Context(), Context()
    rclpy.init(context=inside, domain_id=DOMAIN_ID)
    rclpy.init(context=outside, domain_id=DOMAIN_ID)
    try:
        yield inside, outside
    finally:
        rclpy.try_shutdown(context=inside)
        rclpy.try_shutdown(context=outside)


class _Recording:
    """A process's recording that keeps what it is given."""

    def __init__(self, topics: set[str]) -> None:
        self.topics = topics
        self.written: list[tuple[str, bytes]] = []

    def open(self, publisher: Any) -> bool:
        return publisher.topic_name in self.topics

    def records(self, topic: str) -> bool:
        return topic in self.topics

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        self.written.append((topic, data))


def _until(condition: Callable[[], bool], spin: Callable[[], None]) -> None:
    deadline = time.monotonic() + TIMEOUT
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        spin()


def _process(context: Any, recording: _Recording | None = None) -> tuple[Any, Any, Any, Any]:
    """A process of two nodes on one lean executor and hand-off: source and sink."""
    from qf_ros.executor import LeanExecutor
    from qf_ros.handoff import ProcessHandoff
    from qf_ros.lean_node import LeanNode

    handoff = ProcessHandoff(recording)
    executor = LeanExecutor(context=context, handoff=handoff)
    source = LeanNode("source", context=context, handoff=handoff)
    sink = LeanNode("sink", context=context, handoff=handoff)
    executor.add_node(source)
    executor.add_node(sink)
    return handoff, executor, source, sink


def test_a_message_between_nodes_of_a_process_is_handed_over_without_dds(contexts: Any) -> None:
    from std_msgs.msg import Int32

    inside, _ = contexts
    handoff, executor, source, sink = _process(inside)
    got: list[int] = []
    sink.create_subscription(Int32, "/handed", lambda m: got.append(m.data), 10)
    pub = source.create_publisher(Int32, "/handed", 10)
    order: list[int] = list(range(5))
    source.create_timer(0.01, lambda: [pub.publish(Int32(data=k)) for k in order]
                        if not got else None)
    _until(lambda: len(got) >= 5, lambda: executor.spin_once(timeout_sec=0.05))
    assert got[:5] == order  # in the order published, right after the publishing callback
    assert handoff.handed >= 5 and handoff.sent == 0
    assert pub.outside_readers == 0


def test_bytes_reach_a_raw_subscription_as_bytes_and_an_object_one_as_a_message(
        contexts: Any) -> None:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Int32

    inside, _ = contexts
    _, executor, source, sink = _process(inside)
    raw: list[bytes] = []
    plain: list[int] = []
    sink.create_subscription(Int32, "/mixed", raw.append, 10, raw=True)
    sink.create_subscription(Int32, "/mixed", lambda m: plain.append(m.data), 10)
    pub = source.create_publisher(Int32, "/mixed", 10)
    data = serialize_message(Int32(data=42))
    pub.publish(data)
    executor.spin_once(timeout_sec=0.0)
    _until(lambda: bool(raw and plain), lambda: executor.spin_once(timeout_sec=0.05))
    assert raw == [data] and plain == [42]


def test_with_a_reader_outside_the_process_every_message_goes_by_dds_and_arrives_once(
        contexts: Any) -> None:
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Int32

    inside, outside = contexts
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    handoff, executor, source, sink = _process(inside)
    local: list[int] = []
    sink.create_subscription(Int32, "/both", lambda m: local.append(m.data), qos)
    pub = source.create_publisher(Int32, "/both", qos)
    echo_node = Node("echo", context=outside)
    echoed: list[int] = []
    echo_node.create_subscription(Int32, "/both", lambda m: echoed.append(m.data), qos)
    echo = SingleThreadedExecutor(context=outside)
    echo.add_node(echo_node)

    def spin() -> None:
        handoff.recount(force=True)
        executor.spin_once(timeout_sec=0.02)
        echo.spin_once(timeout_sec=0.02)

    _until(lambda: pub.outside_readers == 1, spin)
    for k in range(10):
        pub.publish(Int32(data=k))
    _until(lambda: len(local) >= 10 and len(echoed) >= 10, spin)
    for _ in range(20):  # anything delivered twice would show up by now
        spin()
    assert local == list(range(10)) and echoed == list(range(10))
    assert handoff.sent == 10
    echo_node.destroy_node()


def test_a_recorded_topic_gives_its_bytes_to_the_process_recording(contexts: Any) -> None:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Int32

    inside, _ = contexts
    recording = _Recording({"/recorded"})
    _, executor, source, _ = _process(inside, recording)
    recorded = source.create_publisher(Int32, "/recorded", 10)
    other = source.create_publisher(Int32, "/not_recorded", 10)
    recorded.publish(Int32(data=7))
    recorded.publish(serialize_message(Int32(data=8)))
    other.publish(Int32(data=9))
    assert recording.written == [("/recorded", serialize_message(Int32(data=7))),
                                 ("/recorded", serialize_message(Int32(data=8)))]
    executor.spin_once(timeout_sec=0.0)


def test_a_destroyed_node_receives_nothing_more(contexts: Any) -> None:
    from std_msgs.msg import Int32

    inside, _ = contexts
    handoff, executor, source, sink = _process(inside)
    got: list[int] = []
    sink.create_subscription(Int32, "/gone", lambda m: got.append(m.data), 10)
    pub = source.create_publisher(Int32, "/gone", 10)
    pub.publish(Int32(data=1))
    executor.remove_node(sink)
    sink.destroy_node()
    pub.publish(Int32(data=2))
    handoff.drain()
    assert got == [] and handoff.local_readers("/gone") == 0


def test_what_an_outside_publisher_sends_on_a_recorded_topic_is_recorded_on_receipt(
        contexts: Any) -> None:
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Int32

    inside, outside = contexts
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    recording = _Recording({"/probe"})
    handoff, executor, source, sink = _process(inside, recording)
    got: list[bytes] = []
    sink.create_subscription(Int32, "/probe", got.append, qos, raw=True)
    own = source.create_publisher(Int32, "/probe", qos)
    foreign = Node("foreign", context=outside).create_publisher(Int32, "/probe", qos)
    _until(lambda: foreign.get_subscription_count() == 1,
           lambda: executor.spin_once(timeout_sec=0.02))
    own.publish(Int32(data=1))  # handed over, recorded at publish
    foreign.publish(b"\x00\x01\x00\x00\x07")  # malformed: recorded as it came
    _until(lambda: len(got) == 2, lambda: executor.spin_once(timeout_sec=0.02))
    assert sorted(data for _, data in recording.written) == sorted(
        [serialize_message(Int32(data=1)), b"\x00\x01\x00\x00\x07"])
    assert handoff.sent == 0
