"""The one place of qf_bag that knows rclpy's types: QoS and message classes."""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import Any

from builtin_interfaces.msg import Time
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.topic_endpoint_info import TopicEndpointInfo
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from qf_interfaces.msg import LockstepAck
from qf_lockstep.protocol import RECORDER_NODE

from .errors import BagTypeError


def message_class(msgtype: str) -> Any:
    """The Python class of ``pkg/msg/Type``.

    :raises BagTypeError: when the package or type cannot be imported.
    """
    try:
        package, kind, name = msgtype.split("/")
        return getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ValueError, ImportError, AttributeError) as error:
        raise BagTypeError(f"cannot import message type {msgtype!r}: {error}") from error


def _time(duration: Duration) -> QosTime:
    sec, nsec = divmod(duration.nanoseconds, 10**9)
    return QosTime(int(sec), int(nsec))


def bag_qos(profile: QoSProfile) -> Qos:
    """rclpy QoS as the offered-QoS entry of a rosbag2 connection (same enum values as rmw)."""
    return Qos(
        history=QosHistory(int(profile.history)),
        depth=int(profile.depth),
        reliability=QosReliability(int(profile.reliability)),
        durability=QosDurability(int(profile.durability)),
        deadline=_time(profile.deadline),
        lifespan=_time(profile.lifespan),
        liveliness=QosLiveliness(int(profile.liveliness)),
        liveliness_lease_duration=_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def subscription_qos(publishers: Sequence[TopicEndpointInfo]) -> QoSProfile:
    """A subscription QoS compatible with every publisher, as ``ros2 bag record`` adapts.

    Reliable only when every publisher is reliable; transient-local only when
    every publisher is, so latched data is received too.
    """
    reliable = bool(publishers) and all(
        p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers
    )
    latched = bool(publishers) and all(
        p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers
    )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=100,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def recorder_announcement(stamp: Time) -> LockstepAck:
    """A restarted recorder's word to the lockstep clock that it records again, at ``stamp``."""
    return LockstepAck(node=RECORDER_NODE, stamp=stamp)
