"""The run's monitor: the latest status of every agent and station, and the live faults.

:class:`MissionMonitor` listens to every agent status and station heartbeat of a
mission (the run's progress, its mission clock, where a restarted plant starts)
and, for ``run_mission``, takes the live fault requests of ``tools/qf_fault.py``
and answers them. The run's other services are attached to it
(:mod:`.membership`, :mod:`.land_all`); in lockstep the clock is a node of its own
(:class:`~qf_lockstep.clock.LockstepClockNode`) on the same executor
(:mod:`qf_ros.run_executor`).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from typing import Any

from rclpy.executors import Executor
from std_msgs.msg import String

from qf_core.names import FAULT_RESULT_TOPIC
from qf_core.stamps import seconds
from qf_core.vocabulary import AgentMode
from qf_interfaces.msg import AgentStatus, GroundStationStatus
from qf_ros.executor import LeanExecutor
from qf_ros.qos import COMMAND_QOS, STATUS_QOS
from qf_ros.run_executor import CountingNode

from .parameter_setter import SET_TIMEOUT, set_int_array
from .subscriptions import monitor_subscriptions

START_QUAD_SERVICE = "/qf_monitor/start_quad"
"""The run's service that starts the agent and plant of a quadcopter taken in live
(``qf_interfaces/srv/Membership``, action ``start``; ``tools/qf_fleet.py add-quad``;
served by :class:`~.membership.StartQuadService`)."""
FRESH_FOR = 1.0  # [s] a station's report older than this says nothing of the mission time
ON_GROUND = 0.05  # [m; world z] at or below: on the ground (the agent's landed height)


@dataclass
class Seen:
    message: object
    at: float  # monotonic receive time [s] (tool-side bookkeeping, not mission logic)


class MissionMonitor(CountingNode):
    """Subscribes to every agent status and station heartbeat of a mission.

    :param quads: (formation, agent) of every quadcopter to listen to.
    :param formations: the formations whose stations to listen to.
    :param live_faults: take live faults (``run_mission``): :attr:`fault_requests`,
        :meth:`answer_fault`.
    :param kwargs: rclpy ``Node`` keyword arguments (a test's ``context``).

    What it subscribes to is :func:`.subscriptions.monitor_subscriptions`, which the
    lockstep clock counts too.
    """

    def __init__(self, quads: list[tuple[int, int]], formations: list[int],
                 live_faults: bool = False, **kwargs: Any) -> None:
        super().__init__("qf_monitor", **kwargs)
        topics = monitor_subscriptions(quads, formations, live_faults)
        self.fault_requests: list[str] = []  # JSON texts on FAULT_REQUEST_TOPIC, in order
        self._fault_ids: set[str] = set()
        if live_faults:  # run_mission: take live faults (tools/qf_fault.py kill)
            self._result_pub = self.create_publisher(String, FAULT_RESULT_TOPIC, COMMAND_QOS)
        for topic in topics.faults:
            self.create_subscription(String, topic, self._on_fault_request, COMMAND_QOS)
        self.agents: dict[int, Seen] = {}
        self.stations: dict[int, Seen] = {}
        self.formations = list(formations)
        self.events: list[str] = []  # lines of the run's callbacks to print, in order
        self._own_executor: Executor | None = None  # a tool's monitor alone (spin_once)
        for topic in topics.agents:
            self.create_subscription(AgentStatus, topic, self._on_agent, STATUS_QOS)
        for topic in topics.stations:
            self.create_subscription(GroundStationStatus, topic, self._on_station, STATUS_QOS)

    def watch_agent(self, formation: int, agent: int) -> None:
        """Listen to the status of quadcopter ``agent`` of ``formation`` (one taken in live)."""
        for topic in monitor_subscriptions([(formation, agent)], []).agents:
            self.create_subscription(AgentStatus, topic, self._on_agent, STATUS_QOS)

    def spin_once(self, timeout_sec: float) -> None:
        """Handle at most one ready callback of the executor this node is on, waiting up to
        ``timeout_sec`` [s] for one; a monitor on none (a tool's, ``tools/qf_fault.py``)
        gets one of its own."""
        executor = self.executor
        if executor is None:
            executor = self._own_executor = LeanExecutor()
            executor.add_node(self)
        executor.spin_once(timeout_sec=timeout_sec)

    def set_parameter(self, node: str, name: str, int_array: list[int],
                      timeout: float = SET_TIMEOUT) -> str:
        """Set an integer-array parameter of ``node``, spinning this node's executor
        (:func:`.parameter_setter.set_int_array`); returns '' or the reason it failed."""
        return set_int_array(self, self.spin_once, node, name, int_array, timeout)

    def destroy_node(self) -> None:
        if self._own_executor is not None:
            self._own_executor.remove_node(self)
            self._own_executor.shutdown(timeout_sec=0.1)
        super().destroy_node()

    def _on_agent(self, msg: AgentStatus) -> None:
        self.handled += 1
        self.agents[int(msg.agent)] = Seen(msg, time.monotonic())

    def _on_station(self, msg: GroundStationStatus) -> None:
        self.handled += 1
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

    def mission_time(self, formation: int, sim_now: float | None = None) -> float | None:
        """Mission time of ``formation`` from whichever station covers it (fresh reports only).

        :param sim_now: sim time [s] in a lockstep run: reports are aged by their
            stamps, not by when they arrived.
        """
        now = time.monotonic() if sim_now is None else sim_now
        for seen in self.stations.values():
            msg: GroundStationStatus = seen.message  # type: ignore[assignment]
            at = seen.at if sim_now is None else seconds(msg.header.stamp)
            if now - at > FRESH_FOR:
                continue
            for f, t in zip(msg.covering, msg.covering_mission_time):
                if f == formation and (msg.phase not in ("waiting",
                                                         "ready") or f != msg.formation):
                    return float(t) + (now - at)
        return None

    def landing_in_overrun(self) -> dict[int, float]:
        """Agent -> height [m; world z] of every agent whose latest status says it is in
        overrun and still in the air (above :data:`ON_GROUND`): it holds, then lands."""
        airborne = {}
        for agent, seen in self.agents.items():
            msg: AgentStatus = seen.message  # type: ignore[assignment]
            z = float(msg.position.z)
            if msg.mode == AgentMode.OVERRUN and math.isfinite(z) and z > ON_GROUND:
                airborne[agent] = z
        return airborne

    def mission_clock(self, sim_now: float | None = None) -> float | None:
        """The mission time [s] of the formation furthest on, None before the start.

        :param sim_now: sim time [s] in a lockstep run.
        """
        times = [t for f in self.formations if (t := self.mission_time(f, sim_now)) is not None]
        return max(times) if times else None


def fmt(value: float | None, spec: str = ".2f") -> str:
    missing = value is None or (isinstance(value, float) and math.isnan(value))
    return "-" if missing else format(value, spec)
