"""A station's links to its quadcopters: their uplinks and, of its own, their statuses.

Each quadcopter the station may command gets an uplink publisher
(``/formation{F}/quad{i}/uplink``, ``VirtualLeaderCommand``) and each of its own
formation a status subscription (``.../status``, ``AgentStatus``), made as it comes
in: from the mission, as the peer's formation is covered, or taken in by
``membership``. The uplinks of ``cut_uplinks`` (settable live, fault injection) are
not sent on; a list that names a quadcopter without an uplink is refused.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription

from qf_core.links import change_cuts, unknown_agents
from qf_core.names import quad_topic
from qf_core.subscriptions import StationSubscriptions
from qf_interfaces.msg import AgentStatus, VirtualLeaderCommand
from qf_ros.qos import COMMAND_QOS, STATUS_QOS

from . import conversions as cv


class StationLinks:
    """Uplink publishers and agent-status subscriptions, made as quadcopters come in.

    :param node: the station node.
    :param subscriptions: what it subscribes to: the statuses of its formation's agents.
    :param on_status: the status callback (the node's lockstep-aware wrapper).
    :param name: the station's name, for the log.
    """

    def __init__(self, node: Node, subscriptions: StationSubscriptions,
                 on_status: Callable[[Any], None], name: str) -> None:
        self._node, self._on_status = node, on_status
        self._formation, self._status_topic = subscriptions.formation, subscriptions.status
        self._name = name
        self._uplinks: dict[tuple[int, int], Publisher] = {}
        self._listening: dict[int, Subscription] = {}
        self._cut: frozenset[int] = frozenset()

    @property
    def cut(self) -> frozenset[int]:
        """The quadcopters whose uplink is cut (``cut_uplinks``)."""
        return self._cut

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

    def send(self, formation: int, agents: Iterable[int], command: VirtualLeaderCommand) -> None:
        """``command`` (signed) on the uplink of each of ``agents`` whose link is not cut."""
        for agent in agents:
            if agent not in self._cut:
                self.uplink(formation, agent).publish(command)

    def listen(self, agent: int) -> Subscription:
        """Subscribe to the status of an own agent (once)."""
        if agent not in self._listening:
            self._listening[agent] = self._node.create_subscription(
                AgentStatus, self._status_topic(agent), self._on_status, STATUS_QOS)
        return self._listening[agent]

    def take_in(self, agent: int) -> None:
        """A quadcopter taken into the own formation: its uplink, and its status."""
        self.uplink(self._formation, agent)
        self.listen(agent)

    def on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Take a change of ``cut_uplinks``, or refuse one naming an unknown quadcopter."""
        for param in params:
            if param.name == "cut_uplinks":
                problem = self._unknown(param.value)
                if problem is not None:
                    return cv.parameters_answer(problem)
                self._change(param.value)
        return cv.parameters_answer()

    def cut_at_start(self, values: Iterable[int]) -> None:
        """The cuts ``cut_uplinks`` gives at start-up (the parameter callback sees only
        later changes), once every uplink is made.

        :raises ValueError: naming a quadcopter the station has no uplink to.
        """
        problem = self._unknown(values)
        if problem is not None:
            raise ValueError(f"{self._name}: {problem}")
        self._change(values)

    def _unknown(self, values: Iterable[int]) -> str | None:
        unknown = unknown_agents(values, known := self.agents)
        return (f"cut_uplinks: unknown agents {unknown}; known {sorted(known)}"
                if unknown else None)

    def _change(self, values: Iterable[int]) -> None:
        change = change_cuts(self._cut, values)
        log = self._node.get_logger()
        change.announce(log.warning, log.info, f"{self._name}: uplink to quad{{}}")
        self._cut = change.now_cut
