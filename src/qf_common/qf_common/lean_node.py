"""A node without rclpy's default QoS-event handlers, so an executor's wait stays cheap.

rclpy gives every publisher and subscription two default event handlers
(incompatible QoS, incompatible type) unless told otherwise. Each is a Python
waitable that the Python executors add to the wait set one by one at every
wait, and then look up in a list (``wt in waitables``, executors.py), which is
quadratic in their number. An agent has 26 of them, a plant 12: with 7
quadcopters in one process most of a lockstep step went into those loops, and
with 49 a single wait took longer than the step. qf's own topics all take
their QoS from :mod:`qf_common.qos`, so among qf nodes the warnings these
handlers log cannot fire; a foreign subscriber with an incompatible profile
(``ros2 topic echo --qos-reliability ...``) is still warned on its own side.
Handlers passed explicitly (``event_callbacks=...``) are kept.
"""

from __future__ import annotations

from typing import Any

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription


class LeanNode(Node):
    """An rclpy node whose publishers and subscriptions carry no default event handlers."""

    def create_publisher(self, *args: Any, **kwargs: Any) -> Publisher:
        kwargs.setdefault("event_callbacks",
                          PublisherEventCallbacks(use_default_callbacks=False))
        return super().create_publisher(*args, **kwargs)

    def create_subscription(self, *args: Any, **kwargs: Any) -> Subscription:
        kwargs.setdefault("event_callbacks",
                          SubscriptionEventCallbacks(use_default_callbacks=False))
        return super().create_subscription(*args, **kwargs)
