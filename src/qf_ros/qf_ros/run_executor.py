"""One executor for the nodes of an entry script (``run_mission.py``: its monitor and, in
lockstep, its clock).

The script spins its nodes itself, between looks at its processes and the steps
of the clock, so it needs an executor that handles what is ready and returns.
One :class:`~qf_ros.executor.LeanExecutor` for the script's whole life:
``rclpy.spin_once`` adds and removes the node at every call, which rebuilds the
wait set (too slow for a clock's barrier). Every node is on it, so whichever
loop spins (the flight, a phase of the clock, a parameter call) the clock's
acknowledgements are handled as they arrive.
"""

from __future__ import annotations

from typing import Any

from qf_ros.executor import LeanExecutor
from qf_ros.lean_node import LeanNode

DRAIN_MOST = 500  # callbacks handled by one drain() at most


class CountingNode(LeanNode):
    """A node of the script whose message callbacks count what they handled
    (:attr:`handled`), so that :meth:`RunExecutor.drain` knows when none is ready."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.handled = 0  # message callbacks run so far


class RunExecutor:
    """The executor of the script's nodes (module docstring)."""

    def __init__(self) -> None:
        self._executor = LeanExecutor()
        self._nodes: list[CountingNode] = []

    def add(self, node: CountingNode) -> None:
        self._executor.add_node(node)
        self._nodes.append(node)

    @property
    def handled(self) -> int:
        """Message callbacks the nodes have run so far."""
        return sum(n.handled for n in self._nodes)

    def spin_once(self, timeout_sec: float) -> None:
        """Handle at most one ready callback, waiting up to ``timeout_sec`` [s] for one."""
        self._executor.spin_once(timeout_sec=timeout_sec)

    def drain(self, timeout_sec: float, most: int = DRAIN_MOST) -> None:
        """Wait up to ``timeout_sec`` [s] for a callback, then handle what else is ready.

        With a large fleet the acknowledgements of one phase (and, before the first
        step, the announcements of every participant) arrive by the hundred; one
        callback per wait let the reader's queue overflow.
        """
        before = self.handled
        self._executor.spin_once(timeout_sec=timeout_sec)
        for _ in range(most):
            if self.handled == before:
                return
            before = self.handled
            self._executor.spin_once(timeout_sec=0.0)

    def destroy(self) -> None:
        """Take the nodes off, shut the executor down and destroy the nodes."""
        for node in self._nodes:
            self._executor.remove_node(node)
        self._executor.shutdown(timeout_sec=0.1)
        for node in self._nodes:
            node.destroy_node()
        self._nodes.clear()
