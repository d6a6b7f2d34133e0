"""The ground station's actions, an adapter of the node (goals in, core, feedback out).

``/formation{F}/ground_station/takeoff``, ``go_to``, ``follow_path`` and ``land``
(``qf_interfaces/action/...``, :class:`~qf_core.vocabulary.StationAction`) are
served for every formation the station commands now: its own, and its peer's
while it covers it (a hand-back takes them away again), so one server at a time
answers a formation's goals. Every goal is accepted by the action protocol and
handed to the core (:class:`~.goal_runner.GoalRunner`), which checks it; a goal
its checks refuse ends at once ``aborted``, with ``refused: <reason>`` as its
result's message, so that a client, ``ros2 action send_goal`` included, sees the
reason. Feedback is published at ``feedback_rate`` on the run's clock; a goal
ends when the core says so (``succeeded``, ``aborted``, ``canceled``), and a
cancel holds the formation where it is.

A goal is not an execute coroutine here: rclpy's executor resumes a pending
coroutine at every wake-up, and a goal runs for minutes. The station's feedback
timer ends goals instead (:class:`qf_ros.actions.GoalServer`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from rclpy.action import CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.node import Node

from qf_core.names import station_action
from qf_core.vocabulary import StationAction
from qf_ros.actions import GoalServer

from . import conversions as cv
from .conversions import ACTION_TYPES
from .coordination import StationCore
from .goal_runner import GoalOutcome, GoalProgress


def end_goal(server: GoalServer, handle: ServerGoalHandle, outcome: GoalOutcome,
             result: object) -> None:
    """End ``handle`` with ``outcome`` and send ``result`` to its clients."""
    {GoalOutcome.SUCCEEDED: handle.succeed, GoalOutcome.ABORTED: handle.abort,
     GoalOutcome.CANCELED: handle.canceled}[outcome]()
    server.send_result(handle, result)


@dataclass
class _Active:
    formation: int
    action: StationAction
    server: GoalServer
    handle: ServerGoalHandle
    token: int


class StationActions:
    """The actions of the formations one station commands.

    :param node: the station node.
    :param core: its core.
    :param now: the node clock [s].
    :param name: the station's name, for the log.
    :param rate: of the feedback and of the servers' update [Hz].
    :param release: called first at every update (the node's lockstep inputs).
    """

    def __init__(self, node: Node, core: StationCore, now: Callable[[], float],
                 name: str, rate: float, release: Callable[[], None]) -> None:
        self._node, self._core, self._now, self.name = node, core, now, name
        self._servers: dict[int, dict[StationAction, GoalServer]] = {}
        self._active: dict[bytes, _Active] = {}
        self._release = release
        node.create_timer(1.0 / rate, self.update)

    def update(self) -> None:
        """Serve the formations commanded now; publish feedback; end the goals that ended."""
        self._release()
        commanding = set(self._core.commanding)
        now = self._now()
        for key, active in list(self._active.items()):
            progress = self._core.goals.progress(active.formation, active.token, now)
            if progress.outcome is None:
                active.handle.publish_feedback(cv.goal_feedback(active.action, progress))
            else:
                self._finish(key, active, progress)
        for formation in commanding - set(self._servers):
            self._servers[formation] = {a: self._serve(formation, a) for a in StationAction}
        for formation in set(self._servers) - commanding:
            for key, active in list(self._active.items()):
                if active.formation == formation:
                    self._finish(key, active, self._core.goals.progress(
                        formation, active.token, now))
            for server in self._servers.pop(formation).values():
                server.destroy()

    def _serve(self, formation: int, action: StationAction) -> GoalServer:
        kind = ACTION_TYPES[action]
        return GoalServer(
            self._node, kind, station_action(formation, action), lambda handle: None,
            goal_callback=lambda goal: GoalResponse.ACCEPT,
            handle_accepted_callback=lambda handle: self._on_goal(formation, action, handle),
            cancel_callback=lambda handle: self._on_cancel(handle))

    def _on_goal(self, formation: int, action: StationAction,
                 handle: ServerGoalHandle) -> None:
        handle.execute()  # accepted -> executing (no coroutine: GoalServer)
        now = self._now()
        token, check = self._core.goals.submit(formation,
                                               cv.goal_request(action, handle.request), now)
        log = self._node.get_logger()
        active = _Active(formation, action, self._servers[formation][action], handle, token)
        key = cv.goal_key(handle.goal_id)
        self._active[key] = active
        if check.accepted:
            log.info(f"{self.name}: formation{formation} {action}: {check.reason}")
        else:
            log.warning(f"{self.name}: formation{formation} {action} refused: {check.reason}")
        for other_key, other in list(self._active.items()):  # preempted, refused: end now
            progress = self._core.goals.progress(other.formation, other.token, now)
            if progress.outcome is not None:
                self._finish(other_key, other, progress)

    def _on_cancel(self, handle: ServerGoalHandle) -> CancelResponse:
        active = self._active.get(cv.goal_key(handle.goal_id))
        if active is None:
            return CancelResponse.REJECT
        check = self._core.goals.cancel(active.formation, active.token, self._now())
        self._node.get_logger().info(f"{self.name}: formation{active.formation} "
                                     f"{active.action} cancel: {check.reason}")
        return CancelResponse.ACCEPT if check.accepted else CancelResponse.REJECT

    def _finish(self, key: bytes, active: _Active, progress: GoalProgress) -> None:
        outcome = progress.outcome or GoalOutcome.ABORTED
        if outcome == GoalOutcome.CANCELED and not active.handle.is_cancel_requested:
            return  # the cancel callback has not moved it to canceling yet: next period
        del self._active[key]
        result = cv.goal_result(active.action, outcome, progress)
        try:
            end_goal(active.server, active.handle, outcome, result)
        except Exception as error:  # an rcl state the client's cancel raced: say, go on
            self._node.get_logger().warning(f"{self.name}: ending a {active.action} goal "
                                            f"as {outcome}: {error}")
        line = f"{self.name}: formation{active.formation} {active.action} {outcome}: " \
               f"{progress.message}"
        if outcome == GoalOutcome.SUCCEEDED:
            self._node.get_logger().info(line)
        else:
            self._node.get_logger().warning(line)
