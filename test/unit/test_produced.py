"""qf_bag.produced: a container's recording on a disk that fills up stops, the flight goes on.

The bag folder is on a real tmpfs of 384 KiB (mounted for the test: root only, as in
CI), so the disk is really full: no fake writer.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

from qf_bag.join import join_bag
from qf_bag.produced import ProducedTopics

TOPIC = "/formation1/quad1/odom"


class _Publisher:
    """What ProducedTopics reads of an rclpy publisher."""

    topic_name = TOPIC

    def __init__(self) -> None:
        from nav_msgs.msg import Odometry
        from rclpy.qos import qos_profile_sensor_data

        self.msg_type = Odometry
        self.qos_profile = qos_profile_sensor_data


def test_a_full_disk_stops_the_recording_with_a_line_and_keeps_what_was_finished(
        tmpfs: Callable[[str], Path], tmp_path: Path) -> None:
    import numpy as np

    from qf_plant_sim.conversions import OdometryWriter

    small_disk = tmpfs("384k")
    lines: list[str] = []
    recording = ProducedTopics(small_disk / "bag", "container_formation1", [TOPIC],
                               lines.append)
    assert recording.open(_Publisher())  # type: ignore[arg-type]
    writer = OdometryWriter(1)
    rng = np.random.default_rng(1)
    for k in range(20_000):  # about 14 MB of odometry: far more than the disk holds
        recording.write(TOPIC, k * 10_000_000, writer.encode(rng.normal(size=12), k))
    recording.close()
    assert isinstance(recording.failure, OSError)
    assert len(lines) == 1 and "stopped" in lines[0] and "No space left" in lines[0]
    # what was finished before the disk filled is there: copied to a disk with room,
    # the bag joins and holds a prefix of the messages, in order
    bag = tmp_path / "bag"
    shutil.copytree(small_disk / "bag", bag)
    report = join_bag(bag)
    kept = report.message_counts.get(TOPIC, 0)
    assert 0 < kept < 20_000
