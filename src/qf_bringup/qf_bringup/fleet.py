"""Operator requests to a running mission: reshape, take a quadcopter in, release one.

``tools/qf_fleet.py`` is the command line; this module builds the requests and
calls the services (the same calls ``ros2 service call`` makes on a ROS install):

* ``/formation{F}/ground_station/reconfigure`` (``qf_interfaces/srv/Reconfigure``);
* ``/formation{F}/ground_station/membership`` (``qf_interfaces/srv/Membership``,
  ``add`` / ``remove``);
* ``/formation{F}/ground_station/hold``, ``/formation{F}/quad{i}/agent/land`` and
  ``/qf/land_all`` (``std_srvs/srv/Trigger``);
* ``/qf_monitor/start_quad`` (``Membership``, ``start``): ``run_mission.py``
  starts the agent and the plant of a new quadcopter with the run's keys and
  clock, records it, and stops it with the run.

``add-quad`` first asks the station to take the quadcopter in (it checks the
number and the slot, so a refusal starts nothing), then has the run start the
two nodes on the ground below the slot and waits until the agent reports; the
join leg of its slot starts from there. ``remove-quad`` asks the station of the
quadcopter's formation to release it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

from geometry_msgs.msg import Point, PoseStamped
from rclpy.node import Node
from std_srvs.srv import Trigger

from qf_core.names import (
    membership_service,
    quad_topic,
    reconfigure_service,
    station_status_topic,
    virtual_leader_topic,
)
from qf_interfaces.msg import AgentStatus, GroundStationStatus
from qf_interfaces.srv import Membership, Reconfigure
from qf_ros.qos import STATUS_QOS

from .monitor import START_QUAD_SERVICE


class FleetError(RuntimeError):
    """A request that could not be made or was refused; the message says why."""


def call(node: Node, kind: Any, name: str, request: Any, timeout: float) -> Any:
    """Call service ``name`` and wait for its answer.

    :raises FleetError: the service is not there, or did not answer, within ``timeout`` [s].
    """
    client = node.create_client(kind, name)
    try:
        if not client.wait_for_service(timeout_sec=timeout):
            raise FleetError(f"no service {name} after {timeout:g} s (ROS_DOMAIN_ID right? "
                             "is the mission running?)")
        future = client.call_async(request)
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            _spin(node, 0.05)
        if not future.done():
            raise FleetError(f"{name} did not answer within {timeout:g} s")
        return future.result()
    finally:
        node.destroy_client(client)


def _spin(node: Node, timeout: float) -> None:
    executor = node.executor
    if executor is not None:
        executor.spin_once(timeout_sec=timeout)


def point(values: Sequence[float]) -> Point:
    """Point of three numbers [m]."""
    return Point(x=float(values[0]), y=float(values[1]), z=float(values[2]))


def reconfigure_request(shape: str, spacing: float, duration: float,
                        offsets: Sequence[float]) -> Reconfigure.Request:
    """A ``Reconfigure`` request; ``offsets`` flat, x y z per agent.

    :raises FleetError: ``offsets`` is not a multiple of three numbers.
    """
    if len(offsets) % 3:
        raise FleetError(f"--offsets: expected x y z per agent, found {len(offsets)} numbers")
    return Reconfigure.Request(shape=shape, spacing=float(spacing), duration=float(duration),
                               offsets=[point(offsets[k:k + 3])
                                        for k in range(0, len(offsets), 3)])


def reshape(node: Node, formation: int, request: Reconfigure.Request,
            timeout: float) -> tuple[bool, str]:
    """Ask the station of ``formation`` to reshape it: (accepted, reason)."""
    answer = call(node, Reconfigure, reconfigure_service(formation), request, timeout)
    return bool(answer.accepted), str(answer.reason)


def wait_for(node: Node, kind: Any, topic: str, timeout: float, what: str) -> Any:
    """The first message on ``topic`` within ``timeout`` [s].

    :raises FleetError: none came.
    """
    got: list[Any] = []
    subscription = node.create_subscription(kind, topic, got.append, STATUS_QOS)
    try:
        deadline = time.monotonic() + timeout
        while not got and time.monotonic() < deadline:
            _spin(node, 0.1)
        if not got:
            raise FleetError(f"no {what} on {topic} within {timeout:g} s")
        return got[-1]
    finally:
        node.destroy_subscription(subscription)


def add_quad(node: Node, formation: int, agent: int, offset: Sequence[float] | None,
             timeout: float) -> tuple[bool, str]:
    """Start quadcopter ``agent`` on the ground below its slot and take it into ``formation``.

    :param offset: its slot offset Δ [m; world]; None: the station's shape is
        extended by one slot one spacing beyond the farthest (see :func:`default_offset`).
    :return: (accepted, reason) of the station.
    """
    station = wait_for(node, GroundStationStatus, station_status_topic(formation), timeout,
                       "heartbeat")
    vl = wait_for(node, PoseStamped, virtual_leader_topic(formation), timeout,
                  "virtual leader").pose.position
    offsets = [(p.x, p.y, p.z) for p in station.offsets]
    chosen = tuple(offset) if offset is not None else default_offset(offsets)
    start = (vl.x + chosen[0], vl.y + chosen[1], 0.0)
    request = Membership.Request(formation=formation, agent=agent, offset=point(chosen),
                                 start=point(start))
    request.action = "add"
    answer = call(node, Membership, membership_service(formation), request, timeout)
    if not answer.accepted:
        return False, str(answer.reason)
    request.action = "start"
    started = call(node, Membership, START_QUAD_SERVICE, request, timeout)
    if not started.accepted:
        remove_quad(node, formation, agent, timeout)
        return False, f"run_mission: {started.reason} (the station released it again)"
    wait_for(node, AgentStatus, quad_topic(formation, agent, "status"), timeout, "status")
    return True, str(answer.reason)


def remove_quad(node: Node, formation: int, agent: int, timeout: float) -> tuple[bool, str]:
    """Ask the station of ``formation`` to release quadcopter ``agent``."""
    answer = call(node, Membership, membership_service(formation), Membership.Request(
        action="remove", formation=formation, agent=agent), timeout)
    return bool(answer.accepted), str(answer.reason)


def trigger(node: Node, name: str, timeout: float) -> tuple[bool, str]:
    """Call the ``std_srvs/srv/Trigger`` service ``name`` (hold, agent/land, land_all)."""
    answer = call(node, Trigger, name, Trigger.Request(), timeout)
    return bool(answer.success), str(answer.message)


def default_offset(offsets: Sequence[Sequence[float]]) -> tuple[float, float, float]:
    """A slot for one more quadcopter: east of the formation, one spacing beyond it.

    The spacing is the least distance between two present slots (10 m for one slot).
    """
    if not offsets:
        return (0.0, 0.0, 0.0)
    gaps = [math.dist(a, b) for k, a in enumerate(offsets) for b in offsets[k + 1:]]
    spacing = min(gaps) if gaps else 10.0
    east = max(offsets, key=lambda o: o[0])
    return (float(east[0]) + spacing, float(east[1]), float(east[2]))


def formation_of(node: Node, agent: int, timeout: float) -> int:
    """The formation whose namespace has quadcopter ``agent``'s status topic.

    :raises FleetError: none within ``timeout`` [s].
    """
    suffix = f"/quad{agent}/status"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for topic, _ in node.get_topic_names_and_types():
            head = topic[:-len(suffix)] if topic.endswith(suffix) else ""
            if head.startswith("/formation") and head[len("/formation"):].isdigit():
                return int(head[len("/formation"):])
        _spin(node, 0.1)
    raise FleetError(f"no quad{agent} in this domain after {timeout:g} s")
