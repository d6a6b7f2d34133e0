"""What a plant publishes: its odometry and, decimated, the same pose on ``/tf``.

Both carry the measured state x_q (:meth:`~.disturbance.Disturbances.measured`) as
CDR bytes (:mod:`.conversions`): ``odom`` every time, the pose in ``world`` (ENU)
and the twist in the body frame (REP 105); ``/tf`` every ``tf_every()``-th time
(:meth:`.settings.PlantSettings.tf_every`: a viewer needs no 100 Hz), the transform
``world`` -> ``formation{F}/quad{i}/base_link``.
"""

from __future__ import annotations

from nav_msgs.msg import Odometry
from rclpy.node import Node
from tf2_msgs.msg import TFMessage

from qf_core.checks import FloatArray
from qf_core.names import TF_TOPIC, quad_topic
from qf_ros.qos import ODOMETRY_QOS, RELIABLE_ODOMETRY_QOS, TF_QOS

from .conversions import OdometryWriter, TransformWriter
from .settings import PlantSettings


class PlantOutputs:
    """The odometry and ``/tf`` publishers of one plant.

    :param node: the plant node, which owns the publishers.
    :param settings: its parameters (formation, quadcopter, lockstep, rates).
    """

    def __init__(self, node: Node, settings: PlantSettings) -> None:
        f, i = settings.formation, settings.agent
        self._odom_pub = node.create_publisher(
            Odometry, quad_topic(f, i, "odom"),
            RELIABLE_ODOMETRY_QOS if settings.lockstep else ODOMETRY_QOS)
        self._odometry = OdometryWriter(i)  # published as CDR bytes (qf_ros.cdr)
        self._tf_every, self._published = settings.tf_every(), 0
        self._tf = TransformWriter(f, i)
        self._tf_pub = (node.create_publisher(TFMessage, TF_TOPIC, TF_QOS)
                        if self._tf_every else None)

    def publish(self, measured: FloatArray, stamp_ns: int) -> None:
        """Odometry of the measured state x_q (paper order) stamped ``stamp_ns`` [ns],
        and every ``tf_every``-th time its pose on ``/tf``."""
        self._odom_pub.publish(self._odometry.encode(measured, stamp_ns))
        self._published += 1
        if self._tf_pub is not None and self._published % self._tf_every == 0:
            self._tf_pub.publish(self._tf.encode(measured, stamp_ns))
