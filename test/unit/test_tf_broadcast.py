"""The TF tree: plants broadcast their bodies, stations their virtual leaders, on ``/tf``.

The encoder is checked against rclpy's serializer (byte for byte) and the real
``tf2_msgs/msg/TFMessage`` (the vendored package: its type hash is ROS 2
Jazzy's). The plant and the station run as real nodes in a private rclpy
``Context`` on a private domain (:data:`DOMAIN_ID`, outside the range
``run_mission.py`` picks from); the plant's ``/tf`` is recorded by the real
recorder and read back from the bag. Waits are on conditions with timeouts.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
from cdr_reference import HEADER, zero_padding
from numpy.testing import assert_allclose
from rclpy.serialization import deserialize_message, serialize_message
from spinning import spin_until

import qf_model as dyn
from qf_core.frames import quaternion_from_euler
from qf_core.stamps import time_of
from qf_plant_sim import conversions as cv
from qf_plant_sim.settings import PlantSettings
from qf_ros.cdr import CdrError, TransformEncoder

DOMAIN_ID = 113
"""Private ROS domain of the node tests (run_mission.py picks 1-100)."""
TIMEOUT = 20.0
"""Longest wait for discovery or delivery [s]."""
JAZZY_TFMESSAGE_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
"""The type hash ROS 2 Jazzy's own tf2_msgs/msg/TFMessage has: RViz and ros2 match on it."""


def _reference(parent: str, child: str, stamp_ns: int, translation: tuple[float, ...],
               rotation: tuple[float, ...]) -> bytes:
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage

    t = TransformStamped()
    t.header.stamp = time_of(stamp_ns)
    t.header.frame_id, t.child_frame_id = parent, child
    tr, q = t.transform.translation, t.transform.rotation
    tr.x, tr.y, tr.z = translation
    q.x, q.y, q.z, q.w = rotation
    # rmw leaves padding uninitialised; the encoder writes zeros
    return zero_padding(serialize_message(TFMessage(transforms=[t])), 2, first=HEADER + 12)


@pytest.mark.parametrize("child", ["a", "ab", "abc", "abcd", "formation1/quad1/base_link",
                                   "formation12/virtual_leader"])
def test_transform_encoder_gives_the_bytes_of_serialize_message(child: str) -> None:
    encoder = TransformEncoder("world", child)
    data = encoder.encode(12_500_000_001, (1.0, -2.0, 3.5), (0.0, 0.1, 0.2, 0.97))
    assert data == _reference("world", child, 12_500_000_001, (1.0, -2.0, 3.5),
                              (0.0, 0.1, 0.2, 0.97))
    assert len(data) == encoder.size


def test_transform_encoder_refuses_what_cdr_cannot_carry() -> None:
    with pytest.raises(CdrError, match="holds a NUL"):
        TransformEncoder("world", "quad\0")
    encoder = TransformEncoder("world", "quad1")
    with pytest.raises(CdrError, match="outside builtin_interfaces/Time"):
        encoder.encode(2**31 * 10**9, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
    with pytest.raises(CdrError, match="expected translation 3, rotation 4"):
        encoder.encode(0, (0.0, 0.0), (0.0, 0.0, 0.0, 1.0))


def test_the_vendored_tfmessage_has_the_type_hash_of_ros2_jazzy() -> None:
    from ament_index_python.packages import get_package_share_directory

    described = Path(get_package_share_directory("tf2_msgs")) / "msg" / "TFMessage.json"
    hashes = json.loads(described.read_text())["type_hashes"]
    assert {h["type_name"]: h["hash_string"] for h in hashes}["tf2_msgs/msg/TFMessage"] \
        == JAZZY_TFMESSAGE_HASH


def test_a_plants_transform_is_the_pose_of_its_odometry() -> None:
    from tf2_msgs.msg import TFMessage

    state = np.zeros(dyn.N_STATES)
    state[[dyn.X, dyn.Y, dyn.Z, dyn.PSI, dyn.THETA, dyn.PHI]] = [4.0, -3.0, 12.0, 0.7, 0.1, -0.2]
    state[[dyn.X_DOT, dyn.Y_DOT, dyn.Z_DOT]] = [1.0, 2.0, 3.0]  # velocities are not in a transform
    tf = deserialize_message(cv.TransformWriter(2, 5).encode(state, 3_000_000_000), TFMessage)
    odom = cv.odometry_from_state(state, time_of(3_000_000_000), 5)
    (t,) = tf.transforms
    assert (t.header.frame_id, t.child_frame_id) == ("world", "formation2/quad5/base_link")
    assert (t.header.stamp.sec, t.header.stamp.nanosec) == (3, 0)
    p, o = odom.pose.pose.position, odom.pose.pose.orientation
    tr, q = t.transform.translation, t.transform.rotation
    assert_allclose([tr.x, tr.y, tr.z, q.x, q.y, q.z, q.w], [p.x, p.y, p.z, o.x, o.y, o.z, o.w])


@pytest.mark.parametrize(("publish_rate", "tf_rate", "every"), [
    (100.0, 25.0, 4), (100.0, 20.0, 5), (100.0, 30.0, 3), (100.0, 100.0, 1), (50.0, 200.0, 1),
    (100.0, 0.0, 0)])
def test_tf_is_the_odometry_decimated_to_the_nearest_whole_ratio(
        publish_rate: float, tf_rate: float, every: int) -> None:
    assert PlantSettings(publish_rate=publish_rate, tf_rate=tf_rate).tf_every() == every


def test_a_plant_broadcasts_every_fourth_odometry_pose_on_tf_and_the_recorder_keeps_it(
        tmp_path: Path) -> None:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from qf_bag.reader import read_messages, topics
    from qf_bag.recorder_node import Recorder
    from qf_plant_sim.plant_node import PlantNode

    bag = tmp_path / "run"
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    executor = SingleThreadedExecutor(context=context)
    plant = PlantNode(context=context, namespace="/formation2/quad5", parameter_overrides=[
        Parameter("formation", value=2), Parameter("agent", value=5),
        Parameter("initial_position", value=[3.0, 4.0, 0.0]), Parameter("tf_rate", value=25.0)])
    recorder = Recorder(context=context, parameter_overrides=[
        Parameter("bag_path", value=str(bag))])
    for node in (plant, recorder):
        executor.add_node(node)

    try:
        spin_until(executor, lambda: recorder.bag.message_count >= 200, TIMEOUT)
    finally:
        executor.shutdown()
        for node in (plant, recorder):
            node.destroy_node()
        rclpy.try_shutdown(context=context)

    assert topics(bag)["/tf"][0] == "tf2_msgs/msg/TFMessage"
    odom = {m.message.header.stamp.sec * 10**9 + m.message.header.stamp.nanosec: m.message
            for m in read_messages(bag, ["/formation2/quad5/odom"])}
    tfs = [m.message.transforms for m in read_messages(bag, ["/tf"])]
    assert len(tfs) >= 10 and all(len(t) == 1 for t in tfs)
    stamps = [t[0].header.stamp.sec * 10**9 + t[0].header.stamp.nanosec for t in tfs]
    assert {t[0].child_frame_id for t in tfs} == {"formation2/quad5/base_link"}
    both = [s for s in stamps if s in odom]
    assert len(both) >= 0.9 * len(stamps)  # odometry is best effort: one may be lost
    for t in tfs:
        tr = t[0].transform.translation
        assert_allclose([tr.x, tr.y], [3.0, 4.0], atol=1e-6)
    # every fourth odometry, never more far apart: at most three odometry between two /tf
    odom_stamps = np.array(sorted(odom))
    between = [int(np.sum((odom_stamps > a) & (odom_stamps < b)))
               for a, b in zip(stamps, stamps[1:])]
    assert max(between) <= 3 and np.mean(between) >= 2.5


def test_a_station_broadcasts_each_commanded_virtual_leader_on_tf() -> None:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from tf2_msgs.msg import TFMessage

    from qf_ground_station.commander import VirtualLeaderCommandPlan
    from qf_ground_station.leader_broadcast import LeaderBroadcast
    from qf_ros.qos import TF_QOS

    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    executor = SingleThreadedExecutor(context=context)
    station = rclpy.create_node("ground_station", namespace="/formation1", context=context)
    viewer = rclpy.create_node("viewer", context=context)
    got: list[TFMessage] = []
    viewer.create_subscription(TFMessage, "/tf", got.append, TF_QOS)
    for node in (station, viewer):
        executor.add_node(node)
    leaders = LeaderBroadcast(station, [1, 2])
    plan = VirtualLeaderCommandPlan(12.0, np.array([10.0, 20.0, 30.0]), 0.5, "track", False, "")
    try:
        deadline = time.monotonic() + TIMEOUT
        while len(got) < 2:
            assert time.monotonic() < deadline, "timed out"
            leaders.publish(2, plan, time_of(7_250_000_000))
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
        for node in (station, viewer):
            node.destroy_node()
        rclpy.try_shutdown(context=context)

    (t,) = got[0].transforms
    assert (t.header.frame_id, t.child_frame_id) == ("world", "formation2/virtual_leader")
    assert (t.header.stamp.sec, t.header.stamp.nanosec) == (7, 250_000_000)
    tr, q = t.transform.translation, t.transform.rotation
    assert_allclose([tr.x, tr.y, tr.z], [10.0, 20.0, 30.0])
    assert_allclose([q.x, q.y, q.z, q.w], quaternion_from_euler(0.5, 0.0, 0.0))
