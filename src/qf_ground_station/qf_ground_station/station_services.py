"""The ground station's services, an adapter of the node (messages in, core, log).

``/formation{F}/ground_station/reconfigure`` (``qf_interfaces/srv/Reconfigure``)
reshapes the station's own formation in flight; ``.../membership``
(``qf_interfaces/srv/Membership``) takes a quadcopter in or releases it. Both
ask the station's core (:mod:`.formation_changes`), which checks the change
before it flies it, and answer ``accepted`` and ``reason``; an accepted change
is logged as information, a refused one as a warning, with the reason.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription

from qf_common.names import membership_service, quad_topic, reconfigure_service
from qf_common.qos import COMMAND_QOS, STATUS_QOS
from qf_interfaces.msg import AgentStatus, VirtualLeaderCommand
from qf_interfaces.srv import Membership, Reconfigure

from . import conversions as cv
from .coordination import StationCore
from .planner.reshape import TransitionCheck

ADD, REMOVE = "add", "remove"
"""The actions of a membership request."""


class StationLinks:
    """Uplink publishers and agent-status subscriptions, made as quadcopters come in.

    :param node: the station node.
    :param formation: its own formation (whose agents' statuses it listens to).
    :param on_status: the status callback (the node's lockstep-aware wrapper).
    """

    def __init__(self, node: Node, formation: int, on_status: Callable[[Any], None]) -> None:
        self._node, self._formation, self._on_status = node, formation, on_status
        self._uplinks: dict[tuple[int, int], Publisher] = {}
        self._listening: dict[int, Subscription] = {}

    @property
    def agents(self) -> set[int]:
        """Every quadcopter with an uplink."""
        return {a for (_, a) in self._uplinks}

    def uplink(self, formation: int, agent: int) -> Publisher:
        """The uplink publisher of ``agent`` (made on first use)."""
        key = (formation, agent)
        if key not in self._uplinks:
            self._uplinks[key] = self._node.create_publisher(
                VirtualLeaderCommand, quad_topic(formation, agent, "uplink"), COMMAND_QOS)
        return self._uplinks[key]

    def listen(self, agent: int) -> Subscription:
        """Subscribe to the status of an own agent (once)."""
        if agent not in self._listening:
            self._listening[agent] = self._node.create_subscription(
                AgentStatus, quad_topic(self._formation, agent, "status"), self._on_status,
                STATUS_QOS)
        return self._listening[agent]

    def take_in(self, agent: int) -> None:
        """A quadcopter taken into the own formation: its uplink, and its status."""
        self.uplink(self._formation, agent)
        self.listen(agent)


class StationServices:
    """The two services of one station.

    :param node: the station node.
    :param core: its core.
    :param now: the node clock [s].
    :param on_member: called with a quadcopter number when one is taken in
        (the node starts its uplink and listens to its status).
    """

    def __init__(self, node: Node, core: StationCore, now: Callable[[], float],
                 on_member: Callable[[int], None]) -> None:
        self._node, self._core, self._now, self._on_member = node, core, now, on_member
        f = core.formation
        self.name = f"formation{f}/ground_station"
        node.create_service(Reconfigure, reconfigure_service(f), self._on_reconfigure)
        node.create_service(Membership, membership_service(f), self._on_membership)

    def _answer(self, what: str, check: TransitionCheck, response: object) -> object:
        log = self._node.get_logger()
        if check.accepted:
            log.info(f"{self.name}: {what} accepted: {check.reason}")
        else:
            log.warning(f"{self.name}: {what} refused: {check.reason}")
        response.accepted, response.reason = check.accepted, check.reason  # type: ignore
        return response

    def _on_reconfigure(self, request: Reconfigure.Request,
                        response: Reconfigure.Response) -> Reconfigure.Response:
        reshape = cv.reshape_request(request)
        check = self._core.reconfigure(reshape, self._now())
        what = f"reshape to {reshape.shape or 'explicit offsets'} over {reshape.duration:g} s"
        self._answer(what, check, response)
        return response

    def _on_membership(self, request: Membership.Request,
                       response: Membership.Response) -> Membership.Response:
        agent, now = int(request.agent), self._now()
        if request.action == ADD:
            check = self._core.add_member(agent, cv.triple(request.offset),
                                          cv.triple(request.start), now)
            if check.accepted:
                self._on_member(agent)
        elif request.action == REMOVE:
            check = self._core.remove_member(agent, now)
        else:
            check = TransitionCheck(False, f"action: expected {ADD} or {REMOVE}, found "
                                           f"{request.action!r}")
        self._answer(f"{request.action} quadcopter {agent}", check, response)
        return response
