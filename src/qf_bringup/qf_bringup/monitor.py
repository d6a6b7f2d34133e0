"""A listening node for tools: the latest status of every agent and station."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import rclpy
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node

from qf_common.names import quad_topic, station_status_topic
from qf_common.qos import STATUS_QOS
from qf_interfaces.msg import AgentStatus, GroundStationStatus


@dataclass
class Seen:
    message: object
    at: float  # monotonic receive time [s] (tool-side bookkeeping, not mission logic)


class MissionMonitor(Node):
    """Subscribes to every agent status and station heartbeat of a mission."""

    def __init__(self, quads: list[tuple[int, int]], formations: list[int]) -> None:
        super().__init__("qf_monitor")
        self.agents: dict[int, Seen] = {}
        self.stations: dict[int, Seen] = {}
        for formation, agent in quads:
            self.create_subscription(AgentStatus, quad_topic(formation, agent, "status"),
                                     self._on_agent, STATUS_QOS)
        for formation in formations:
            self.create_subscription(GroundStationStatus, station_status_topic(formation),
                                     self._on_station, STATUS_QOS)

    def _on_agent(self, msg: AgentStatus) -> None:
        self.agents[int(msg.agent)] = Seen(msg, time.monotonic())

    def _on_station(self, msg: GroundStationStatus) -> None:
        self.stations[int(msg.formation)] = Seen(msg, time.monotonic())

    def mission_time(self, formation: int) -> float | None:
        """Mission time of ``formation`` from whichever station covers it (fresh reports only)."""
        now = time.monotonic()
        for seen in self.stations.values():
            msg: GroundStationStatus = seen.message  # type: ignore[assignment]
            if now - seen.at > 1.0:
                continue
            for f, t in zip(msg.covering, msg.covering_mission_time):
                if f == formation and (msg.phase not in ("waiting", "ready") or f != msg.formation):
                    return float(t) + (now - seen.at)
        return None

    def set_parameter(self, node: str, name: str, int_array: list[int], timeout: float = 2.0) -> str:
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
                rclpy.spin_once(self, timeout_sec=0.05)
            if not future.done():
                return f"{node}: no answer to set {name}"
            result = future.result().results[0]
            return "" if result.successful else f"{node}: {result.reason}"
        finally:
            self.destroy_client(client)


def fmt(value: float | None, spec: str = ".2f") -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else format(value, spec)
