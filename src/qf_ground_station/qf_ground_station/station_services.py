"""The ground station's services, an adapter of the node (messages in, core, log).

``/formation{F}/ground_station/reconfigure`` (``qf_interfaces/srv/Reconfigure``)
reshapes the station's own formation in flight; ``.../membership``
(``qf_interfaces/srv/Membership``) takes a quadcopter in or releases it. Both
ask the station's core (:mod:`.formation_changes`), which checks the change
before it flies it, and answer ``accepted`` and ``reason``; an accepted change
is logged as information, a refused one as a warning, with the reason.

The operator's commands (``std_srvs/srv/Trigger``, ``success`` and ``message``):
``.../hold`` stops the formation's virtual leader where it is;
``/formation{F}/quad{i}/agent/land``, served here for each member, releases that
quadcopter (as ``membership`` ``remove``), so it lands where it is; the land order
of ``/qf/land_all`` (topic ``/qf/land_order``, latched) lands everything the station
commands. Each reaches the agents only as the station's signed commands.
"""

from __future__ import annotations

from collections.abc import Callable

from rclpy.node import Node
from rclpy.service import Service
from std_msgs.msg import Empty
from std_srvs.srv import Trigger

from qf_core.names import (
    agent_land_service,
    hold_service,
    membership_service,
    reconfigure_service,
)
from qf_interfaces.srv import Membership, Reconfigure
from qf_mission.reshape import TransitionCheck
from qf_ros.qos import LATCHED_QOS

from . import conversions as cv
from .coordination import StationCore

ADD, REMOVE = "add", "remove"
"""The actions of a membership request."""


class StationServices:
    """The services of one station, and its land order.

    :param node: the station node.
    :param core: its core.
    :param now: the node clock [s].
    :param on_member: called with a quadcopter number when one is taken in
        (the node starts its uplink and listens to its status).
    :param land_order: the land order's topic
        (:class:`qf_core.subscriptions.StationSubscriptions`).
    """

    def __init__(self, node: Node, core: StationCore, now: Callable[[], float],
                 on_member: Callable[[int], None], land_order: str) -> None:
        self._node, self._core, self._now, self._on_member = node, core, now, on_member
        f = core.formation
        self.name = f"formation{f}/ground_station"
        node.create_service(Reconfigure, reconfigure_service(f), self._on_reconfigure)
        node.create_service(Membership, membership_service(f), self._on_membership)
        node.create_service(Trigger, hold_service(f), self._on_hold)
        node.create_subscription(Empty, land_order, self._on_land_order, LATCHED_QOS)
        self._agent_land: dict[int, Service] = {}
        for agent in core.commanders[f].slots.members:
            self._serve_agent_land(agent)

    def _serve_agent_land(self, agent: int) -> None:
        if agent not in self._agent_land:
            self._agent_land[agent] = self._node.create_service(
                Trigger, agent_land_service(self._core.formation, agent),
                lambda request, response: self._on_agent_land(agent, response))

    def _trigger(self, what: str, check: TransitionCheck,
                 response: Trigger.Response) -> Trigger.Response:
        self._log(what, check)
        return cv.trigger_answer(response, check)

    def _on_hold(self, request: Trigger.Request,
                 response: Trigger.Response) -> Trigger.Response:
        return self._trigger("hold", self._core.hold(self._now()), response)

    def _on_agent_land(self, agent: int, response: Trigger.Response) -> Trigger.Response:
        check = self._core.remove_member(agent, self._now())
        return self._trigger(f"land quadcopter {agent}", check, response)

    def _on_land_order(self, msg: Empty) -> None:
        line = self._core.land_all(self._now())
        self._node.get_logger().warning(f"{self.name}: land order (/qf/land_all): {line}")

    def _log(self, what: str, check: TransitionCheck) -> None:
        log = self._node.get_logger()
        if check.accepted:
            log.info(f"{self.name}: {what} accepted: {check.reason}")
        else:
            log.warning(f"{self.name}: {what} refused: {check.reason}")

    def _on_reconfigure(self, request: Reconfigure.Request,
                        response: Reconfigure.Response) -> Reconfigure.Response:
        reshape = cv.reshape_request(request)
        check = self._core.reconfigure(reshape, self._now())
        self._log(f"reshape to {reshape.shape or 'explicit offsets'} over "
                  f"{reshape.duration:g} s", check)
        return cv.change_answer(response, check)

    def _on_membership(self, request: Membership.Request,
                       response: Membership.Response) -> Membership.Response:
        change, now = cv.membership_request(request), self._now()
        agent = change.agent
        if change.action == ADD:
            check = self._core.add_member(agent, change.offset, change.start, now)
            if check.accepted:
                self._on_member(agent)
                self._serve_agent_land(agent)
        elif change.action == REMOVE:
            check = self._core.remove_member(agent, now)
        else:
            check = TransitionCheck(False, f"action: expected {ADD} or {REMOVE}, found "
                                           f"{change.action!r}")
        self._log(f"{change.action} quadcopter {agent}", check)
        return cv.change_answer(response, check)
