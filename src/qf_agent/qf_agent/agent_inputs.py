"""The agent's command inputs, an adapter of the node (messages in, checks, core, log).

A quadcopter hears its station on ``uplink`` (``VirtualLeaderCommand``), its
configured neighbours on their ``relay`` (``CommandRelay``) and its watched
neighbours on their ``status`` (``AgentStatus``). A command or a relay passes the
signature gate first (:mod:`qf_core.signing`); then every message is converted
(:mod:`.conversions`) and checked (:mod:`.input_checks`) before the core takes it.
A refused message is counted, logged and dropped, and nothing else happens. A relay
from a quadcopter in ``cut_relays_from`` (settable live) is dropped before anything:
its link is down. An uplink command the core relays goes on to the neighbours
exactly as it came, signed by this agent's key.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Final

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.subscription import Subscription

from qf_core.links import change_cuts
from qf_core.names import quad_topic
from qf_core.signing import Sealed
from qf_interfaces.msg import AgentStatus, CommandRelay, VirtualLeaderCommand
from qf_lockstep.node_side import NodeInputs
from qf_ros.qos import COMMAND_QOS, STATUS_QOS

from . import conversions as cv
from . import input_checks as checks
from .agent_core import UPLINK, AgentCore
from .settings import AgentSettings

LOG_THROTTLE: Final = 1.0  # [s] between two logs of one repeated refusal


class AgentInputs:
    """The uplink, relay and neighbour-status subscriptions of one agent, and its relays.

    :param node: the agent node, which owns the subscriptions and the relay publisher.
    :param core: its core.
    :param settings: its parameters.
    :param inputs: the node's inputs (lockstep or wall clock), which call the handlers.
    """

    def __init__(self, node: Node, core: AgentCore, settings: AgentSettings,
                 inputs: NodeInputs) -> None:
        self._node, self._core, self._settings = node, core, settings
        self._cut_relays: frozenset[int] = frozenset()
        f, i = settings.formation, settings.agent
        self._relay_pub = node.create_publisher(CommandRelay, quad_topic(f, i, "relay"),
                                                COMMAND_QOS)
        topics = settings.subscriptions()  # the agent's declaration, which the clock counts
        self.subscriptions: list[Subscription] = [node.create_subscription(
            VirtualLeaderCommand, topics.uplink, inputs.callback(0, self._on_uplink),
            COMMAND_QOS)]
        self.subscriptions += [node.create_subscription(
            CommandRelay, topic, inputs.callback(1, self._on_relay), COMMAND_QOS)
            for topic in topics.relays]
        self.subscriptions += [node.create_subscription(
            AgentStatus, topic, inputs.callback(2, self._on_neighbour_status), STATUS_QOS)
            for topic in topics.statuses]
        # cuts given at start-up hold from the first relay: the parameter callback
        # only sees changes made after it was added
        self._change_cuts(settings.cut_relays_from)

    @property
    def cut_relays(self) -> frozenset[int]:
        """The quadcopters whose relays are dropped (``cut_relays_from``)."""
        return self._cut_relays

    def on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Take a change of ``cut_relays_from``: the relay links cut and restored."""
        for param in params:
            if param.name == "cut_relays_from":
                self._change_cuts(param.value)
        return cv.parameters_taken()

    def _change_cuts(self, values: Iterable[int]) -> None:
        change, log = change_cuts(self._cut_relays, values), self._node.get_logger()
        change.announce(log.warning, log.info,
                        f"quad{self._settings.agent}: relay link from quad{{}}")
        self._cut_relays = change.now_cut

    def refuse(self, kind: str, reason: str) -> None:
        """Count and log a refused input message of ``kind`` (one call site, one severity)."""
        count = self._core.refusals.count(kind)
        self._node.get_logger().error(f"quad{self._settings.agent}: refused {kind} ({count} so "
                                      f"far): {reason}", throttle_duration_sec=LOG_THROTTLE)

    def log_refusals(self, now: float) -> None:
        """The gate's refusals since the last line, at ``now`` [s] (always a warning)."""
        for line in self._core.warning_lines(now):
            self._node.get_logger().warning(line)

    def _admitted(self, msg: VirtualLeaderCommand, now: float, channel: object,
                  relay: Sealed | None = None) -> bool:
        """Whether the gate lets ``msg`` (and its relay) through; refusals: counted, logged."""
        if self._core.gate.admit(cv.signed_command(msg), now, channel, relay) is None:
            return True
        self.log_refusals(now)
        return False

    def _on_uplink(self, msg: VirtualLeaderCommand, now: float) -> None:
        if not self._admitted(msg, now, UPLINK):
            return
        try:
            command = self._core.local(cv.command_from_message(msg, self._settings.agent))
            problem = checks.command_problem(command, cv.command_formation(msg),
                                             self._settings.formation)
        except ValueError as error:
            problem = str(error)
        if problem is not None:
            self.refuse("uplink", problem)
            return
        position = self._core.on_uplink(command, now)
        if position is not None:
            self._relay_pub.publish(cv.relay_message(
                msg, self._core.agent, position, self._node.get_clock().now().to_msg(),
                self._core.signer))

    def _on_relay(self, msg: CommandRelay, now: float) -> None:
        relayed_by, relayed = cv.relay_of(msg)
        if relayed_by in self._cut_relays:
            return  # the link drops it: it never reaches source selection
        if not self._admitted(relayed, now, relayed_by, cv.sealed_relay(msg)):
            return  # the relayer's and the station's signatures: neither can be altered
        try:
            command = self._core.local(cv.command_from_message(relayed, self._settings.agent))
        except ValueError as error:
            self.refuse("relay", f"from quad{relayed_by}: {error}")
            return
        relayer = cv.relayer_position(msg)
        problem = checks.relay_problem(relayed_by, relayer, command, cv.command_formation(relayed),
                                       self._settings.neighbours, self._settings.formation)
        if problem is not None:
            self.refuse("relay", problem)
            return
        self._core.selector.on_relay(relayed_by, relayer, command, now)

    def _on_neighbour_status(self, msg: AgentStatus, now: float) -> None:
        agent, formation, position = cv.neighbour_of(msg)
        if np.all(np.isnan(position)):
            return  # NaN: the neighbour has no odometry yet (AgentStatus.position)
        problem = checks.neighbour_problem(agent, formation, position,
                                           self._settings.formation, self._settings.watched)
        if problem is not None:
            self.refuse("neighbour status", problem)
            return
        self._core.neighbours.heard(agent, position, now)
