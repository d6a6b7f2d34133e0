"""A station's virtual leaders for people: ``/formation{F}/virtual_leader`` and ``/tf``.

Each period the station commands a formation it publishes the leader's pose
(``geometry_msgs/PoseStamped`` [m; world ENU], yaw about z) and broadcasts it as
the transform ``world`` -> ``formation{F}/virtual_leader``, so RViz and Foxglove
draw it in the TF tree beside the plants' ``formation{F}/quad{i}/base_link``.
"""

from __future__ import annotations

from collections.abc import Iterable

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from tf2_msgs.msg import TFMessage

from qf_core.frames import quaternion_from_euler
from qf_core.names import TF_TOPIC, WORLD_FRAME, virtual_leader_frame, virtual_leader_topic
from qf_core.stamps import nanoseconds
from qf_ros.cdr import TransformEncoder
from qf_ros.qos import STATUS_QOS, TF_QOS

from .commander import VirtualLeaderCommandPlan
from .conversions import virtual_leader_pose


class LeaderBroadcast:
    """The pose and TF publishers of the virtual leaders of ``formations``.

    :param node: the station's node, which owns the publishers.
    :param formations: the formations it may command (its own and its peer's).
    """

    def __init__(self, node: Node, formations: Iterable[int]) -> None:
        formations = tuple(formations)
        self._poses = {f: node.create_publisher(PoseStamped, virtual_leader_topic(f), STATUS_QOS)
                       for f in formations}
        self._frames = {f: TransformEncoder(WORLD_FRAME, virtual_leader_frame(f))
                        for f in formations}
        self._tf = node.create_publisher(TFMessage, TF_TOPIC, TF_QOS)

    def publish(self, formation: int, plan: VirtualLeaderCommandPlan, stamp: Time) -> None:
        """The leader of ``formation`` now (``plan``), stamped ``stamp``, on both topics."""
        self._poses[formation].publish(virtual_leader_pose(plan, stamp))
        x, y, z = (float(v) for v in plan.position)
        self._tf.publish(self._frames[formation].encode(
            nanoseconds(stamp), (x, y, z), quaternion_from_euler(plan.yaw, 0.0, 0.0)))
