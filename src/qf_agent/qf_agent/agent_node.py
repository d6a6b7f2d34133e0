"""Agent node ``/formation{F}/quad{i}/agent``: one quadcopter's on-board controller.

A timer on the node clock (sim time works) runs the control period at
``control_rate``: the failover core picks the command source (own uplink, a
neighbour's relay, or none), guidance turns the command into the tracked
reference (virtual leader + formation offset) and the LQR PI law of the scheme
(servomechanism or explicit model following, one implementation) gives the
control (:mod:`qf_agent.agent_core`). The node relays direct commands to its
neighbours at ``relay_rate`` and publishes its status at ``status_rate``.
"""

from __future__ import annotations

from typing import Any, Final

import numpy as np
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from qf_common.lifecycle import run_node
from qf_common.links import change_cuts
from qf_common.names import quad_topic
from qf_common.parameters import declare_settings
from qf_common.qos import COMMAND_QOS, CONTROL_QOS, ODOMETRY_QOS, STATUS_QOS
from qf_common.vocabulary import CommandSource
from qf_interfaces.msg import AgentStatus, CommandRelay, ControlInput, VirtualLeaderCommand

from . import conversions as cv
from . import input_checks as checks
from .agent_core import AgentCore
from .settings import AgentSettings

LOG_THROTTLE: Final = 1.0  # [s] between two logs of one repeated refusal


class AgentNode(Node):
    """On-board controller of one quadcopter."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("agent", **kwargs)
        s = self.settings = declare_settings(self, AgentSettings)
        self._cut_relays: frozenset[int] = frozenset()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.core = AgentCore(s)  # refuses a bad design with the reason

        f, i = s.formation, s.agent
        self._control_pub = self.create_publisher(ControlInput, quad_topic(f, i, "control"),
                                                  CONTROL_QOS)
        self._status_pub = self.create_publisher(AgentStatus, quad_topic(f, i, "status"),
                                                 STATUS_QOS)
        self._relay_pub = self.create_publisher(CommandRelay, quad_topic(f, i, "relay"),
                                                COMMAND_QOS)
        self.create_subscription(Odometry, quad_topic(f, i, "odom"), self._on_odometry,
                                 ODOMETRY_QOS)
        self.create_subscription(VirtualLeaderCommand, quad_topic(f, i, "uplink"),
                                 self._on_uplink, COMMAND_QOS)
        for n in sorted(s.neighbours):
            self.create_subscription(CommandRelay, quad_topic(f, n, "relay"), self._on_relay,
                                     COMMAND_QOS)
        for namespace in s.watched:
            self.create_subscription(AgentStatus, f"{namespace}/status",
                                     self._on_neighbour_status, STATUS_QOS)
        self.create_timer(self.core.period, self._control_step)
        self.create_timer(1.0 / s.status_rate, self._publish_status)
        self.get_logger().info(
            f"quad{i}: {s.scheme}, offset {list(s.formation_offset)} m, {s.control_rate:g} Hz, "
            f"relays from {sorted(s.neighbours) or 'nobody'}")
        self.get_logger().info(f"quad{i}: design: {self.core.design_summary}")

    # -- inputs ---------------------------------------------------------------
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for param in params:
            if param.name == "cut_relays_from":
                change = change_cuts(self._cut_relays, param.value)
                log = self.get_logger()
                change.announce(log.warning, log.info,
                                f"quad{self.settings.agent}: relay link from quad{{}}")
                self._cut_relays = change.now_cut
        return SetParametersResult(successful=True)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _refuse(self, kind: str, reason: str) -> None:
        """Count and log a refused input message (one call site, one severity)."""
        count = self.core.refusals.count(kind)
        self.get_logger().error(f"quad{self.settings.agent}: refused {kind} ({count} so far): "
                                f"{reason}", throttle_duration_sec=LOG_THROTTLE)

    def _on_odometry(self, msg: Odometry) -> None:
        state = cv.state_from_odometry(msg)
        problem = checks.state_problem(state)
        if problem is not None:
            self._refuse("odom", problem)
            return
        self.core.on_odometry(state)

    def _on_uplink(self, msg: VirtualLeaderCommand) -> None:
        now = self._now()
        try:
            command = cv.command_from_message(msg)
        except ValueError as error:
            self._refuse("uplink", str(error))
            return
        problem = checks.command_problem(command, int(msg.formation), self.settings.formation)
        if problem is not None:
            self._refuse("uplink", problem)
            return
        position = self.core.on_uplink(command, now)
        if position is not None:
            self._relay_pub.publish(cv.relay_message(msg, self.settings.agent, position,
                                                     self.get_clock().now().to_msg()))

    def _on_relay(self, msg: CommandRelay) -> None:
        if msg.relayed_by in self._cut_relays:
            return  # the link drops it: it never reaches source selection
        try:
            command = cv.command_from_message(msg.command)
        except ValueError as error:
            self._refuse("relay", f"from quad{msg.relayed_by}: {error}")
            return
        relayer = cv.position_of(msg.relayer_position)
        problem = (checks.sender_problem(int(msg.relayed_by), self.settings.neighbours, "relay")
                   or checks.position_problem(relayer, "relayer position")
                   or checks.command_problem(command, int(msg.command.formation),
                                             self.settings.formation))
        if problem is not None:
            self._refuse("relay", problem)
            return
        self.core.selector.on_relay(int(msg.relayed_by), relayer, command, self._now())

    def _on_neighbour_status(self, msg: AgentStatus) -> None:
        position = cv.position_of(msg.position)
        if not np.all(np.isfinite(position)):
            return  # NaN: the neighbour has no odometry yet (AgentStatus.position)
        problem = checks.position_problem(position, "neighbour position")
        if int(msg.formation) != self.settings.formation:
            problem = f"status of quad{msg.agent} of formation {msg.formation}"
        if problem is not None:
            self._refuse("neighbour status", problem)
            return
        self.core.neighbours.heard(int(msg.agent), position, self._now())

    # -- periodic work --------------------------------------------------------
    def _control_step(self) -> None:
        period = self.core.step(self._now())
        if period is None:
            return  # no fresh odometry: nothing to control on
        log, agent = self.get_logger(), self.settings.agent
        if period.switched is not None:
            t = period.switched
            text = f"quad{agent}: command source {t.from_source} -> {t.to_source} ({t.reason})"
            # one severity per call site: rclpy refuses a call site that changes it
            if t.to_source == CommandSource.NONE:
                log.warning(text)
            else:
                log.info(text)
        if period.mode_change is not None:
            log.info(f"quad{agent}: mode {period.mode_change[0]} -> {period.mode_change[1]}")
        if period.refused is not None:
            log.error(f"quad{agent}: control step refused: {period.refused}",
                      throttle_duration_sec=LOG_THROTTLE)
        if period.control is not None:
            self._control_pub.publish(cv.control_message(period.control,
                                                         self.get_clock().now().to_msg()))

    def _publish_status(self) -> None:
        report = self.core.report(self._now())
        self._status_pub.publish(cv.status_message(report, self.get_clock().now().to_msg()))


def main(args: list[str] | None = None) -> int:
    return run_node(AgentNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
