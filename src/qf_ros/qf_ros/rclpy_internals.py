"""Every use of rclpy's private names outside :mod:`qf_ros.executor` and :mod:`qf_ros.actions`.

rclpy has no public way to do these, and qf needs them on its hot path or for
its process layouts; they are written for :data:`RCLPY_VERSION` and checked
against it (:func:`version_problem`, pinned by ``test/unit/test_rclpy_version.py``),
since a private name may change in any release. The executor (a subclass of
rclpy's ``Executor``) and the goal server (of ``ActionServer``) read their base
classes' private members themselves; they are in this package too.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, Final

from rclpy.clock import ROSClock
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.subscription import Subscription

RCLPY_VERSION: Final = "7.1.5"
"""rclpy's own version (its ``package.xml``, as ``ros2 pkg xml rclpy`` shows it) that the
private uses of this package were written for; the PyPI wheel ``ros-jazzy-rclpy``
7.1.6 carries it."""

RCLError: Final[type[Exception]] = rclpy_implementation.RCLError
"""The C extension's error for a failed rcl call (an entity destroyed behind its node)."""

WaitSet: Final[Any] = rclpy_implementation.WaitSet
"""The C extension's wait set: the lean executor builds its own (rclpy's is rebuilt each wait)."""


def installed_rclpy_version() -> str:
    """The version in the ``package.xml`` of the rclpy found on the ament index."""
    from ament_index_python.packages import get_package_share_directory

    manifest = Path(get_package_share_directory("rclpy")) / "package.xml"
    version = ET.parse(manifest).getroot().findtext("version")
    return (version or "").strip()


def version_problem() -> str | None:
    """Why the installed rclpy may not be the one qf's private uses were written for, or None."""
    found = installed_rclpy_version()
    if found == RCLPY_VERSION:
        return None
    return (f"rclpy {found} is installed, but qf_ros uses private names of rclpy "
            f"{RCLPY_VERSION} (qf_ros.rclpy_internals, qf_ros.executor, qf_ros.actions): "
            "check each against the new version, then update RCLPY_VERSION")


def takes_message_only(subscription: Subscription) -> bool:
    """Whether ``subscription``'s callback takes the message alone (not with its info)."""
    return bool(subscription._callback_type is Subscription.CallbackType.MessageOnly)


def clock_subscription(node: Node) -> Subscription:
    """The ``/clock`` subscription of ``node``'s time source (``use_sim_time`` true).

    :raises RuntimeError: when the node is not on sim time.
    """
    subscription = node._time_source._clock_sub
    if subscription is None:
        raise RuntimeError(f"{node.get_fully_qualified_name()} has no /clock subscription "
                           "(use_sim_time is false)")
    return subscription


def follow_time_source(host: Node, node: Node) -> None:
    """Drive ``node``'s ROS clock from ``host``'s time source, dropping ``node``'s own.

    ``node``'s ``/clock`` subscription is destroyed; its clock (the node's own, not
    a host's offset view of it) is attached to the host's time source, so one
    ``/clock`` subscription sets the time of every node of a process. rclpy has no
    public accessor for a node's time source.
    """
    node._time_source.detach_node()
    clock = Node.get_clock(node)
    assert isinstance(clock, ROSClock)
    host._time_source.attach_clock(clock)
