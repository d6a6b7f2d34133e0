"""qf_bag.rolling.RollingBag: the recorder's bag split by duration reads as one bag.

Real writers into a real folder; read back with the project's reader and with
``rosbags``, as ``analyze_bag.py`` and users do.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from qf_bag.reader import read_messages
from qf_bag.rolling import RollingBag
from qf_bag.splits import split_files
from qf_bag.typestore import qf_typestore

TOPICS = ("/a", "/b")
STEP_NS = 10_000_000  # [ns] 100 Hz


def _record(folder: Path, seconds: float, split_s: float) -> int:
    bag = RollingBag(folder, qf_typestore(), max_duration_ns=round(split_s * 1e9))
    for topic in TOPICS:
        bag.add_topic(topic, "std_msgs/msg/String")
    steps = round(seconds * 1e9 / STEP_NS)
    for k in range(steps):
        for topic in TOPICS:
            bag.write(topic, k * STEP_NS, serialize_message(String(data=f"{topic}{k}")))
    bag.close()
    assert bag.message_count == steps * len(TOPICS)
    return bag.splits


def test_a_bag_split_by_duration_holds_every_message_in_order(tmp_path: Path) -> None:
    folder = tmp_path / "run"
    splits = _record(folder, seconds=25.0, split_s=10.0)
    assert splits == 3 and len(split_files(folder)) == 3  # [0, 10), [10, 20), [20, 25)
    messages = list(read_messages(folder))
    assert len(messages) == 2500 * len(TOPICS)
    stamps = [m.timestamp_ns for m in messages if m.topic == TOPICS[0]]
    assert stamps == [k * STEP_NS for k in range(2500)]  # none lost at a boundary, none twice
    assert [m.message.data for m in messages[:2]] == ["/a0", "/b0"]

    from rosbags.highlevel import AnyReader
    with AnyReader([folder]) as reader:
        assert reader.message_count == 2500 * len(TOPICS)
        assert {c.topic for c in reader.connections} == set(TOPICS)


def test_a_duration_of_zero_keeps_one_split(tmp_path: Path) -> None:
    assert _record(tmp_path / "run", seconds=3.0, split_s=0.0) == 1


def test_a_negative_duration_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="split duration"):
        RollingBag(tmp_path / "run", qf_typestore(), max_duration_ns=-1)
