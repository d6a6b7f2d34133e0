"""The ``/recorder`` node restarted into its run's folder records the next split.

The node runs in a private rclpy ``Context`` on a private domain (:data:`DOMAIN_ID`,
outside the range ``run_mission.py`` picks from), with a publisher node of the
same context; the test waits on conditions with timeouts (discovery, then enough
messages), never on fixed sleeps. Twice a recorder records a few messages and is
destroyed, the second time with ``append`` set: the bag then has two splits that
read as one, in time order, with every message recorded.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from spinning import spin_until

import qf_model as dyn
from qf_bag.errors import BagExistsError
from qf_bag.reader import read_messages, topics
from qf_bag.recording import stop_split
from qf_bag.rolling import RollingBag
from qf_bag.splits import split_files
from qf_bag.typestore import qf_typestore
from qf_plant_sim.conversions import OdometryWriter

DOMAIN_ID = 101
"""Private ROS domain of the test (run_mission.py picks 1-100)."""
TIMEOUT = 15.0
"""Longest wait for discovery or delivery [s]."""
TOPIC = "/bagsafe_test/chatter"
WANTED = 5
"""Messages each recorder must record before it is stopped."""


def test_a_restarted_recorder_with_append_writes_the_next_split(tmp_path: Path) -> None:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from std_msgs.msg import String

    from qf_bag.recorder_node import Recorder

    bag = tmp_path / "run"
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    executor = SingleThreadedExecutor(context=context)
    talker = rclpy.create_node("talker", context=context)
    publisher = talker.create_publisher(String, TOPIC, 10)
    sent = [0]

    def publish() -> None:
        sent[0] += 1
        publisher.publish(String(data=f"m{sent[0]}"))

    talker.create_timer(0.02, publish)
    executor.add_node(talker)

    def record(append: bool) -> int:
        recorder = Recorder(context=context, parameter_overrides=[
            Parameter("bag_path", value=str(bag)), Parameter("append", value=append),
            Parameter("exclude_topics", value=["/rosout", "/parameter_events"])])
        executor.add_node(recorder)
        try:
            spin_until(executor, lambda: recorder.bag.message_count >= WANTED, TIMEOUT)
        finally:
            executor.remove_node(recorder)
            recorder.destroy_node()
        return recorder.bag.message_count

    try:
        first = record(append=False)
        with pytest.raises(BagExistsError):
            Recorder(context=context, parameter_overrides=[Parameter("bag_path", value=str(bag))])
        second = record(append=True)
    finally:
        executor.shutdown()
        talker.destroy_node()
        rclpy.try_shutdown(context=context)

    assert [p.name for p in split_files(bag)] == ["run_0.mcap", "run_1.mcap"]
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert [f["message_count"] for f in meta["files"]] == [first, second]
    assert topics(bag)[TOPIC] == ("std_msgs/msg/String", first + second)
    received = list(read_messages(bag, [TOPIC]))
    stamps = [m.timestamp_ns for m in received]
    assert stamps == sorted(stamps) and len(received) == first + second
    numbers = [int(m.message.data[1:]) for m in received]
    assert numbers == sorted(numbers)


def test_a_recorder_stopped_by_a_full_disk_says_what_its_split_kept(tmp_path: Path) -> None:
    bag = RollingBag(tmp_path / "run", qf_typestore())
    bag.add_topic("/formation1/quad1/odom", "nav_msgs/msg/Odometry")
    encode = OdometryWriter(1).encode
    for k in range(3):
        bag.write("/formation1/quad1/odom", 1_000_000_000 + k * 10_000_000,
                  encode(dyn.hover_state((0.0, 0.0, 5.0)), k))
    line = stop_split(bag, OSError(28, "No space left on device"))
    messages, size = bag.writer.kept  # whole chunks only: the open one is not kept
    assert line.startswith(f"disk full at {bag.writer.split}: recording stopped ([Errno 28] ")
    assert f"; kept {messages} messages ({size} bytes) up to t = " in line
    assert line.endswith(" s of its clock, the split closed, readable up to there")
    assert sum(1 for _ in read_messages(tmp_path / "run")) == messages
