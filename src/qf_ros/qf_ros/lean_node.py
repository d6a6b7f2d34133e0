"""A node without rclpy's default QoS-event handlers, so an executor's wait stays cheap.

rclpy gives every publisher and subscription two default event handlers
(incompatible QoS, incompatible type) unless told otherwise. Each is a Python
waitable that the Python executors add to the wait set one by one at every
wait, and then look up in a list (``wt in waitables``, executors.py), which is
quadratic in their number. An agent has 26 of them, a plant 12: with 7
quadcopters in one process most of a lockstep step went into those loops, and
with 49 a single wait took longer than the step. qf's own topics all take
their QoS from :mod:`qf_ros.qos`, so among qf nodes the warnings these
handlers log cannot fire; a foreign subscriber with an incompatible profile
(``ros2 topic echo --qos-reliability ...``) is still warned on its own side.
Handlers passed explicitly (``event_callbacks=...``) are kept.

In a composed process the node also takes part in the process's local hand-off
(:class:`qf_ros.handoff.ProcessHandoff`, given as ``handoff``): its
publishers hand messages to the process's subscriptions, and its subscriptions
are registered there.
"""

from __future__ import annotations

from typing import Any

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription

from .handoff import ProcessHandoff
from .rclpy_internals import takes_message_only


class LeanNode(Node):
    """An rclpy node whose publishers and subscriptions carry no default event handlers.

    :param handoff: the process's local hand-off, or None (a node alone, or rclpy's
        own executors, which do not run the hand-off's queue).
    """

    entities_version = 0
    """Changes whenever a timer, subscription, service, client, guard condition or
    waitable is created or destroyed: :class:`qf_ros.executor.LeanExecutor` keeps
    what it waits on until then."""

    def __init__(self, *args: Any, handoff: ProcessHandoff | None = None,
                 **kwargs: Any) -> None:
        self._handoff = None  # rclpy's Node.__init__ creates publishers: plain ones
        super().__init__(*args, **kwargs)
        self._handoff = handoff

    def _changed(self) -> None:
        self.entities_version += 1

    def create_timer(self, *args: Any, **kwargs: Any) -> Any:
        self._changed()
        return super().create_timer(*args, **kwargs)

    def create_service(self, *args: Any, **kwargs: Any) -> Any:
        self._changed()
        return super().create_service(*args, **kwargs)

    def create_client(self, *args: Any, **kwargs: Any) -> Any:
        self._changed()
        return super().create_client(*args, **kwargs)

    def create_guard_condition(self, *args: Any, **kwargs: Any) -> Any:
        self._changed()
        return super().create_guard_condition(*args, **kwargs)

    def add_waitable(self, waitable: Any) -> None:
        self._changed()
        super().add_waitable(waitable)

    def remove_waitable(self, waitable: Any) -> None:
        self._changed()
        super().remove_waitable(waitable)

    def destroy_timer(self, timer: Any) -> bool:
        self._changed()
        return super().destroy_timer(timer)

    def destroy_service(self, service: Any) -> bool:
        self._changed()
        return super().destroy_service(service)

    def destroy_client(self, client: Any) -> bool:
        self._changed()
        return super().destroy_client(client)

    def destroy_guard_condition(self, guard: Any) -> bool:
        self._changed()
        return super().destroy_guard_condition(guard)

    def create_publisher(self, *args: Any, **kwargs: Any) -> Publisher:
        kwargs.setdefault("event_callbacks",
                          PublisherEventCallbacks(use_default_callbacks=False))
        publisher = super().create_publisher(*args, **kwargs)
        handoff = getattr(self, "_handoff", None)
        return publisher if handoff is None else handoff.wrap(self, publisher)

    def create_subscription(self, *args: Any, **kwargs: Any) -> Subscription:
        kwargs.setdefault("event_callbacks",
                          SubscriptionEventCallbacks(use_default_callbacks=False))
        self._changed()
        subscription = super().create_subscription(*args, **kwargs)
        handoff = getattr(self, "_handoff", None)
        if (handoff is not None
                and takes_message_only(subscription)):
            handoff.add_subscription(self, subscription, subscription.callback,
                                     subscription.msg_type, subscription.raw)
        return subscription

    def destroy_publisher(self, publisher: Publisher) -> bool:
        plain = getattr(publisher, "plain", publisher)  # a hand-off publisher: its rclpy one
        if self._handoff is not None:
            self._handoff.remove_publisher(plain)
        return super().destroy_publisher(plain)

    def destroy_subscription(self, subscription: Subscription) -> bool:
        self._changed()
        if self._handoff is not None:
            self._handoff.remove_subscription(subscription)
        return super().destroy_subscription(subscription)

    def destroy_node(self) -> None:
        self._changed()
        if self._handoff is not None:
            self._handoff.forget(self)
        super().destroy_node()
