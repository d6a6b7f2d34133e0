"""An action server whose goals its owner ends, not an execute coroutine.

rclpy's executor resumes a pending coroutine at every wake-up, and a goal of qf
runs for minutes: the owner (a node's timer) ends each goal instead. Written for
the ``ActionServer`` of :data:`qf_ros.rclpy_internals.RCLPY_VERSION`, whose
private members it reads.
"""

from __future__ import annotations

from typing import Any

from rclpy.action import ActionServer
from rclpy.action.server import ServerGoalHandle


class GoalServer(ActionServer):  # type: ignore[misc]
    """rclpy's ActionServer whose goals are ended by :meth:`send_result`.

    ``execute`` moves a goal to executing and then, in rclpy, starts a coroutine
    that must return its result; here nothing is started, and :meth:`send_result`
    does what the end of that coroutine does (rclpy 7.1: ``ActionServer._execute_goal``).
    """

    def notify_execute(self, goal_handle: ServerGoalHandle, execute_callback: Any) -> None:
        pass  # the goal runs in the owner's core; send_result() ends it

    def send_result(self, goal_handle: ServerGoalHandle, result: Any) -> None:
        """Send ``result`` to the clients of ``goal_handle``, which the owner has just
        ended (``succeed``, ``abort`` or ``canceled``)."""
        response = self._action_type.Impl.GetResultService.Response()
        response.status, response.result = goal_handle.status, result
        self._result_futures[bytes(goal_handle.goal_id.uuid)].set_result(response)
