"""A station's virtual leaders for people: ``/formation{F}/virtual_leader``, ``/tf``, markers.

Each period the station commands a formation it publishes the leader's pose
(``geometry_msgs/PoseStamped`` [m; world ENU], yaw about z) and broadcasts it as
the transform ``world`` -> ``formation{F}/virtual_leader``, so RViz and Foxglove
draw it in the TF tree beside the plants' ``formation{F}/quad{i}/base_link``.
Every ``MARKER_PERIOD`` it publishes ``/formation{F}/markers``
(``visualization_msgs/MarkerArray``) of what it commands: the leader, the slots,
its own quadcopters where they report and their relay links.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Final

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from qf_core.frames import quaternion_from_euler
from qf_core.names import (
    TF_TOPIC,
    WORLD_FRAME,
    formation_markers_topic,
    virtual_leader_frame,
    virtual_leader_topic,
)
from qf_core.stamps import nanoseconds
from qf_ros.cdr import TransformEncoder
from qf_ros.qos import STATUS_QOS, TF_QOS

from .commander import VirtualLeaderCommandPlan
from .conversions import formation_markers, virtual_leader_pose
from .coordination import StationCore

MARKER_PERIOD: Final = 0.5  # [s] visualisation markers: slow, they are for people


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


class FormationMarkers:
    """The marker publishers of the formations a station may command, on a timer.

    :param node: the station's node, which owns the publishers and the timer.
    :param core: its core (what it commands, the last plans, its agents' positions).
    :param release: called first at every period (the node's lockstep inputs).
    """

    def __init__(self, node: Node, core: StationCore, release: Callable[[], None]) -> None:
        self._node, self._core, self._release = node, core, release
        self._pubs = {f: node.create_publisher(MarkerArray, formation_markers_topic(f),
                                               STATUS_QOS) for f in core.commanders}
        node.create_timer(MARKER_PERIOD, self.publish)

    def publish(self) -> None:
        """The markers of every formation commanded now that has a plan yet."""
        self._release()
        stamp = self._node.get_clock().now().to_msg()
        core = self._core
        for formation in core.commanding:
            last = core.commanders[formation].last
            if last is not None:
                positions = core.positions if formation == core.formation else {}
                self._pubs[formation].publish(formation_markers(
                    core.mission.formation(formation), last, positions, stamp))
