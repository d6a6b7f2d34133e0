"""QoS profiles of qf's topics, chosen once so every node and tool agrees.

Commands and control are reliable depth 10 (ros2/examples habit); odometry is
best effort (sensor data: the newest sample matters, a late one is useless);
status and heartbeats are reliable depth 10 so the recorder keeps every switch.
In lockstep sim time odometry is reliable too: a step's sample must not be lost.
``/tf`` is what tf2's ``TransformBroadcaster`` offers (reliable, volatile, depth
100), so RViz's and Foxglove's TF listeners match it as they match any broadcaster.
"""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

COMMAND_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE
)
CONTROL_QOS = COMMAND_QOS
STATUS_QOS = COMMAND_QOS
ODOMETRY_QOS: QoSProfile = qos_profile_sensor_data
RELIABLE_ODOMETRY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=5, reliability=ReliabilityPolicy.RELIABLE
)
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""The land order: a station started after it hears it too (and never takes off)."""
TF_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
