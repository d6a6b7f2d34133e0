"""A tiny ground station of real rclpy servers, for the tests of qf_client.

It serves formation 1's ``takeoff``, ``go_to`` and ``land`` actions (not
``follow_path``, so a missing server can be tested), its ``hold`` and ``reconfigure``
services and ``/qf/land_all``, publishes its heartbeat, and ``/clock`` running
:data:`SIM_RATE` times faster than the wall clock. Its semantics are the station's
(docs/interfaces.md): a goal that fails a check is accepted and aborted with
``refused: <reason>``, a newer goal preempts the running one (``preempted``), a cancel
ends the goal CANCELED, a goal flown to its end SUCCEEDED.

The virtual leader flies :data:`STEP` wall seconds at a time at the goal's speed.
"""

from __future__ import annotations

import functools
import math
import threading
import time
from typing import Any

import rclpy
from rclpy.action import ActionServer, CancelResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from qf_core.names import (
    LAND_ALL_SERVICE,
    hold_service,
    reconfigure_service,
    station_action,
    station_status_topic,
)
from qf_core.vocabulary import StationAction, StationPhase
from qf_interfaces.action import GoTo, Land, Takeoff
from qf_interfaces.msg import GroundStationStatus
from qf_interfaces.srv import Reconfigure
from qf_ros.qos import STATUS_QOS

FORMATION = 1
MAX_SPEED = 4.0  # [m/s] above it a goal is refused
MIN_SPACING = 5.0  # [m] a reshape closer than that is refused
STEP = 0.05  # [s; wall] of the leader's flight between two feedbacks
SIM_RATE = 10.0  # sim seconds per wall second of the fake /clock
ACTIONS = {StationAction.TAKEOFF: Takeoff, StationAction.GO_TO: GoTo, StationAction.LAND: Land}


class FakeStation:
    """The servers above, in a private context on ``domain``, spun in a thread."""

    def __init__(self, domain: int) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("fake_station", context=self.context)
        self.leader = [0.0, 0.0, 0.0]
        self.current: Any = None  # the goal flown now; a newer one preempts it
        self.holds = 0
        group = ReentrantCallbackGroup()
        for action, kind in ACTIONS.items():
            ActionServer(self.node, kind, station_action(FORMATION, action),
                         functools.partial(self._execute, kind), callback_group=group,
                         cancel_callback=lambda _: CancelResponse.ACCEPT)
        self.node.create_service(Trigger, hold_service(FORMATION), self._hold)
        self.node.create_service(Trigger, LAND_ALL_SERVICE, self._land_all)
        self.node.create_service(Reconfigure, reconfigure_service(FORMATION), self._reshape)
        self._status = self.node.create_publisher(GroundStationStatus,
                                                  station_status_topic(FORMATION), STATUS_QOS)
        self._clock = self.node.create_publisher(Clock, "/clock", 10)
        self._started = time.monotonic()
        self.node.create_timer(0.01, self._tick)
        self.executor = MultiThreadedExecutor(num_threads=4, context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()

    def _tick(self) -> None:
        sim_ns = int((time.monotonic() - self._started) * SIM_RATE * 1e9)
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = divmod(sim_ns, 10**9)
        self._clock.publish(clock)
        self._status.publish(GroundStationStatus(
            station="formation1/ground_station", formation=FORMATION, covering=[FORMATION],
            phase=StationPhase.READY))

    def _target(self, goal: Any) -> tuple[list[float], float, str]:
        """(where, speed [m/s], why refused or '') of a goal."""
        request = goal.request
        if isinstance(request, Takeoff.Goal):
            return [*self.leader[:2], request.height], MAX_SPEED, ""
        if isinstance(request, Land.Goal):
            return [*self.leader[:2], 0.0], MAX_SPEED, ""
        p = request.position
        why = (f"speed {request.speed:g} m/s above the mission's max_speed {MAX_SPEED:g} m/s"
               if request.speed > MAX_SPEED else "")
        return [p.x, p.y, p.z], request.speed or MAX_SPEED, why

    def _execute(self, kind: Any, goal: Any) -> Any:
        result = kind.Result()
        target, speed, why = self._target(goal)
        if why:
            goal.abort()
            result.message = f"refused: {why}"
            return result
        self.current = goal
        while True:
            gap = [t - p for t, p in zip(target, self.leader)]
            left = math.hypot(*gap)
            feedback = kind.Feedback(distance_left=left, formation_rms_error=0.1,
                                     mission_time=time.monotonic())
            feedback.leader_position.x, feedback.leader_position.y, feedback.leader_position.z = (
                self.leader)
            goal.publish_feedback(feedback)
            if self.current is not goal:
                goal.abort()
                result.message = "preempted by a newer goal"
                break
            if goal.is_cancel_requested:
                goal.canceled()
                result.message = "cancelled: held"
                break
            if left < 1e-9:
                goal.succeed()
                result.success, result.message = True, "reached"
                break
            fly = min(1.0, speed * STEP / left)
            self.leader = [p + fly * g for p, g in zip(self.leader, gap)]
            time.sleep(STEP)
        result.position.x, result.position.y, result.position.z = self.leader
        return result

    def _hold(self, request: Any, response: Any) -> Any:
        self.holds += 1
        response.success = True
        response.message = f"formation {FORMATION} held at {self.leader}"
        return response

    def _land_all(self, request: Any, response: Any) -> Any:
        response.success, response.message = True, "land order sent"
        return response

    def _reshape(self, request: Any, response: Any) -> Any:
        if request.spacing < MIN_SPACING:
            response.reason = (f"spacing {request.spacing:g} m below min_separation "
                               f"{MIN_SPACING:g} m")
        else:
            response.accepted, response.reason = True, f"reshape into {request.shape}"
        return response

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2.0)
        self._thread.join(timeout=5.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
