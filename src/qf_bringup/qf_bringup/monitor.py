"""A listening node for tools: the latest status of every agent and station.

In a lockstep run it is also the clock: it publishes ``/clock`` and
``/lockstep/step`` and hands the acknowledgements to the run's
:class:`~qf_bringup.lockstep.Barrier` (:mod:`qf_common.lockstep`).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from qf_common.lockstep import (
    ACK_TOPIC,
    LOCKSTEP_QOS,
    RECORDER_NODE,
    STEP_TOPIC,
    SUBSCRIBERS_QOS,
    SUBSCRIBERS_TOPIC,
)
from qf_core.names import (
    FAULT_REQUEST_TOPIC,
    FAULT_RESULT_TOPIC,
    quad_topic,
    station_status_topic,
)
from qf_core.stamps import nanoseconds, seconds, time_of
from qf_interfaces.msg import AgentStatus, GroundStationStatus, LockstepAck, LockstepSubscribers
from qf_interfaces.srv import Membership
from qf_ros.executor import LeanExecutor
from qf_ros.lean_node import LeanNode
from qf_ros.qos import COMMAND_QOS, STATUS_QOS

from .lockstep import Barrier

DRAIN_MOST = 500  # callbacks handled by one drain() at most
START_QUAD_SERVICE = "/qf_monitor/start_quad"
"""The run's service that starts the agent and plant of a quadcopter taken in live
(``qf_interfaces/srv/Membership``, action ``start``; ``tools/qf_fleet.py add-quad``)."""


@dataclass
class Seen:
    message: object
    at: float  # monotonic receive time [s] (tool-side bookkeeping, not mission logic)


class MissionMonitor(LeanNode):
    """Subscribes to every agent status and station heartbeat of a mission."""

    def __init__(self, quads: list[tuple[int, int]], formations: list[int],
                 barrier: Barrier | None = None, live_faults: bool = False) -> None:
        super().__init__("qf_monitor")
        self.fault_requests: list[str] = []  # JSON texts on FAULT_REQUEST_TOPIC, in order
        self._fault_ids: set[str] = set()
        if live_faults:  # run_mission: take live faults (tools/qf_fault.py kill)
            self._result_pub = self.create_publisher(String, FAULT_RESULT_TOPIC, COMMAND_QOS)
            self.create_subscription(String, FAULT_REQUEST_TOPIC, self._on_fault_request,
                                     COMMAND_QOS)
        self.agents: dict[int, Seen] = {}
        self.stations: dict[int, Seen] = {}
        self.barrier = barrier
        self.events: list[str] = []  # barrier lines to print
        self.recorder_ready = False  # a restarted recorder announced it records
        self._handled = 0  # callbacks run so far (drain() stops when none is ready)
        # one executor for the node's life: rclpy.spin_once adds and removes the node
        # at every call, which rebuilds the wait set (too slow for a clock's barrier)
        self._executor = LeanExecutor()
        self._executor.add_node(self)
        if barrier is not None:
            self._clock_pub = self.create_publisher(Clock, "/clock", LOCKSTEP_QOS)
            self._step_pub = self.create_publisher(Clock, STEP_TOPIC, LOCKSTEP_QOS)
            self._subscribers_pub = self.create_publisher(LockstepSubscribers,
                                                          SUBSCRIBERS_TOPIC, SUBSCRIBERS_QOS)
            self.create_subscription(LockstepAck, ACK_TOPIC, self._on_ack, LOCKSTEP_QOS)
        for formation, agent in quads:
            self.create_subscription(AgentStatus, quad_topic(formation, agent, "status"),
                                     self._on_agent, STATUS_QOS)
        for formation in formations:
            self.create_subscription(GroundStationStatus, station_status_topic(formation),
                                     self._on_station, STATUS_QOS)

    def offer_start_quad(self, handler: Callable[[Membership.Request], str]) -> None:
        """Offer ``/qf_monitor/start_quad``: ``handler`` starts the quadcopter's nodes and
        returns '' or why not (the run's :meth:`~qf_bringup.run.Run.start_quad`)."""
        def on_request(request: Membership.Request,
                       response: Membership.Response) -> Membership.Response:
            problem = (handler(request) if request.action == "start"
                       else f"action: expected start, found {request.action!r}")
            response.accepted = not problem
            response.reason = problem or (f"quad{request.agent} of formation "
                                          f"{request.formation} started")
            if not problem:
                self.create_subscription(AgentStatus,
                                         quad_topic(request.formation, request.agent, "status"),
                                         self._on_agent, STATUS_QOS)
            self.events.append(f"run_mission: start quad{request.agent}: {response.reason}")
            return response
        self.create_service(Membership, START_QUAD_SERVICE, on_request)

    def spin_once(self, timeout_sec: float) -> None:
        """Handle at most one ready callback, waiting up to ``timeout_sec`` [s] for one."""
        self._executor.spin_once(timeout_sec=timeout_sec)

    def drain(self, timeout_sec: float, most: int = DRAIN_MOST) -> None:
        """Wait up to ``timeout_sec`` [s] for a callback, then handle what else is ready.

        With a large fleet the acknowledgements of one phase (and, before the first
        step, the announcements of every participant) arrive by the hundred; one
        callback per wait let the reader's queue overflow.
        """
        before = self._handled
        self._executor.spin_once(timeout_sec=timeout_sec)
        for _ in range(most):
            if self._handled == before:
                return
            before = self._handled
            self._executor.spin_once(timeout_sec=0.0)

    def destroy_node(self) -> None:
        self._executor.remove_node(self)
        self._executor.shutdown(timeout_sec=0.1)
        super().destroy_node()

    def _on_agent(self, msg: AgentStatus) -> None:
        self._handled += 1
        self.agents[int(msg.agent)] = Seen(msg, time.monotonic())

    def _on_station(self, msg: GroundStationStatus) -> None:
        self._handled += 1
        self.stations[int(msg.formation)] = Seen(msg, time.monotonic())

    def _on_fault_request(self, msg: String) -> None:
        self.fault_requests.append(msg.data)

    def answer_fault(self, request_id: str, ok: bool, line: str) -> None:
        """Tell ``tools/qf_fault.py`` what came of its request (FAULT_RESULT_TOPIC)."""
        self._result_pub.publish(String(data=json.dumps(
            {"id": request_id, "ok": ok, "line": line})))

    def first_time(self, request_id: str) -> bool:
        """Whether a request id is new (the tool sends a request until it is answered)."""
        new = request_id not in self._fault_ids
        self._fault_ids.add(request_id)
        return new

    def _on_ack(self, msg: LockstepAck) -> None:
        assert self.barrier is not None
        self._handled += 1
        stamp_ns = nanoseconds(msg.stamp)
        if msg.node == RECORDER_NODE:  # a restarted recorder is ready: not a participant
            self.recorder_ready = True
            return
        for node in (msg.node, *msg.nodes):  # a composed process acknowledges for all its nodes
            event = self.barrier.on_ack(node, stamp_ns)
            if event is not None:
                self.events.append(event)

    def publish_step(self, stamp_ns: int) -> None:
        """``/lockstep/step``: the plants integrate up to ``stamp_ns`` [ns; sim time]."""
        self._step_pub.publish(Clock(clock=time_of(stamp_ns)))

    def clock_readers(self) -> int:
        """Subscriptions matched with the clock's ``/clock`` writer."""
        return int(self._clock_pub.get_subscription_count())

    def publish_clock(self, stamp_ns: int) -> None:
        """``/clock``: sim time is ``stamp_ns`` [ns]."""
        self._clock_pub.publish(Clock(clock=time_of(stamp_ns)))

    def publish_subscribers(self, expected: dict[str, int]) -> None:
        """``/lockstep/subscribers``: how many subscriptions each topic has (latched)."""
        self._subscribers_pub.publish(LockstepSubscribers(
            topics=list(expected), counts=list(expected.values())))

    def matched(self, expected: dict[str, int]) -> list[str]:
        """Topics with fewer subscribers than ``expected`` (topic -> count) says."""
        return [t for t, n in expected.items() if self.count_subscribers(t) < n]

    def unrecorded(self, topics: Iterable[str], recorder: str = "recorder") -> list[str]:
        """Topics with a publisher that node ``recorder`` does not subscribe to (yet)."""
        return [t for t in topics if self.count_publishers(t) > 0 and not any(
            info.node_name == recorder for info in self.get_subscriptions_info_by_topic(t))]

    def mission_time(self, formation: int, sim_now: float | None = None) -> float | None:
        """Mission time of ``formation`` from whichever station covers it (fresh reports only).

        :param sim_now: sim time [s] in a lockstep run: reports are aged by their
            stamps, not by when they arrived.
        """
        now = time.monotonic() if sim_now is None else sim_now
        for seen in self.stations.values():
            msg: GroundStationStatus = seen.message  # type: ignore[assignment]
            at = seen.at if sim_now is None else seconds(msg.header.stamp)
            if now - at > 1.0:
                continue
            for f, t in zip(msg.covering, msg.covering_mission_time):
                if f == formation and (msg.phase not in ("waiting",
                                                         "ready") or f != msg.formation):
                    return float(t) + (now - at)
        return None

    def set_parameter(self, node: str, name: str, int_array: list[int],
                      timeout: float = 2.0) -> str:
        """Set an integer-array parameter of ``node``; returns '' or the reason it failed."""
        client = self.create_client(SetParameters, f"{node}/set_parameters")
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                return f"{node}: parameter service not available"
            request = SetParameters.Request()
            request.parameters = [ParameterMsg(name=name, value=ParameterValue(
                type=ParameterType.PARAMETER_INTEGER_ARRAY, integer_array_value=int_array))]
            future = client.call_async(request)
            deadline = time.monotonic() + timeout
            while not future.done() and time.monotonic() < deadline:
                self.spin_once(0.05)
            if not future.done():
                return f"{node}: no answer to set {name}"
            result = future.result().results[0]
            return "" if result.successful else f"{node}: {result.reason}"
        finally:
            self.destroy_client(client)


def fmt(value: float | None, spec: str = ".2f") -> str:
    missing = value is None or (isinstance(value, float) and math.isnan(value))
    return "-" if missing else format(value, spec)
