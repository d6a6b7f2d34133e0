"""A node of a graph test on a run's ROS domain: it watches one agent's status and
is spun by hand, in its own context (rclpy's global state is left alone)."""

from __future__ import annotations

import time
from collections.abc import Callable

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

from qf_interfaces.msg import AgentStatus
from qf_ros.qos import STATUS_QOS


class DomainNode:
    """``name`` on ``domain``, keeping the latest status on ``status_topic``."""

    def __init__(self, name: str, domain: int, status_topic: str) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.status: AgentStatus | None = None
        self.node.create_subscription(AgentStatus, status_topic, self._on_status, STATUS_QOS)

    def _on_status(self, msg: AgentStatus) -> None:
        self.status = msg

    def wait_for(self, predicate: Callable[[], bool], what: str, timeout: float,
                 fail: bool = True) -> None:
        """Spin until ``predicate()``; after ``timeout`` [s; wall] fail (or return)."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                if not fail:
                    return
                raise AssertionError(f"timed out waiting for {what}; last status {self.status}")
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
