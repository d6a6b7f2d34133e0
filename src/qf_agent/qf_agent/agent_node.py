"""Agent node ``/formation{F}/quad{i}/agent``: one quadcopter's on-board controller.

A timer on the node clock (sim time works) runs the control period at
``control_rate``: the failover core picks the command source (own uplink, a
neighbour's relay, or none) among the commands whose signature and freshness
the formation key and replay window admit (:mod:`qf_common.signing`), guidance
turns the command into the tracked reference (virtual leader + formation
offset) and the LQR PI law of the scheme (servomechanism or explicit model
following, one implementation) gives the control (:mod:`qf_agent.agent_core`).
The node relays direct commands to its neighbours at ``relay_rate`` and
publishes its status at ``status_rate``.
"""

from __future__ import annotations

from typing import Any, Final

from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from qf_common.checks import all_finite
from qf_common.lifecycle import run_node
from qf_common.links import change_cuts
from qf_common.names import quad_topic
from qf_common.parameters import declare_settings
from qf_common.qos import COMMAND_QOS, CONTROL_QOS, ODOMETRY_QOS, STATUS_QOS
from qf_common.signing import node_key
from qf_common.vocabulary import CommandSource
from qf_interfaces.msg import AgentStatus, CommandRelay, ControlInput, VirtualLeaderCommand

from . import conversions as cv
from .agent_core import AgentCore
from .settings import AgentSettings

LOG_THROTTLE: Final = 1.0  # [s] between two logs of one repeated refusal
UPLINK: Final = "uplink"  # the replay-window channel of the own uplink (relayers: numbers)


class AgentNode(Node):
    """On-board controller of one quadcopter."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("agent", **kwargs)
        s = self.settings = declare_settings(self, AgentSettings)
        self._cut_relays: frozenset[int] = frozenset()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        key = node_key(s.key_file, s.signing, f"quad{s.agent}")  # no key: refuse to start
        self.core = AgentCore(s, key)  # refuses a bad design with the reason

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
        if key is None:
            self.get_logger().warning(f"quad{i}: signing:=false: accepting UNSIGNED commands")
        else:
            self.get_logger().info(f"quad{i}: commands must be signed with {s.key_file}")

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

    def _on_odometry(self, msg: Odometry) -> None:
        state = cv.state_from_odometry(msg)
        if not all_finite(state):
            self.get_logger().error(f"quad{self.settings.agent}: refused non-finite odometry",
                                    throttle_duration_sec=LOG_THROTTLE)
            return
        self.core.on_odometry(state)

    def _admitted(self, msg: VirtualLeaderCommand, now: float, channel: object) -> bool:
        """Whether the signature gate lets ``msg`` through; a refusal is counted and logged."""
        if self.core.gate.admit(cv.signed_command(msg), now, channel) is None:
            return True
        self._log_refusals(now)
        return False

    def _log_refusals(self, now: float) -> None:
        """At most one line per second and reason (one call site: always a warning)."""
        for refusal, count, station, channel in self.core.gate.due(now):
            where = "uplink" if channel == UPLINK else f"relay from quad{channel}"
            self.get_logger().warning(
                f"quad{self.settings.agent}: refused {count} {refusal} command(s) on the "
                f"{where} claiming to be from {station!r}")

    def _on_uplink(self, msg: VirtualLeaderCommand) -> None:
        now = self._now()
        if not self._admitted(msg, now, UPLINK):
            return
        try:
            command = cv.command_from_message(msg)
        except ValueError as error:
            self.get_logger().error(f"quad{self.settings.agent}: refused uplink command: {error}",
                                    throttle_duration_sec=LOG_THROTTLE)
            return
        position = self.core.on_uplink(command, now)
        if position is not None:
            self._relay_pub.publish(cv.relay_message(msg, self.settings.agent, position,
                                                     self.get_clock().now().to_msg()))

    def _on_relay(self, msg: CommandRelay) -> None:
        if msg.relayed_by in self._cut_relays:
            return  # the link drops it: it never reaches source selection
        if not self._admitted(msg.command, self._now(), int(msg.relayed_by)):
            return  # the station's own signature: a relayer cannot alter the command
        try:
            command = cv.command_from_message(msg.command)
        except ValueError as error:
            self.get_logger().error(
                f"quad{self.settings.agent}: refused relay from quad{msg.relayed_by}: {error}",
                throttle_duration_sec=LOG_THROTTLE)
            return
        self.core.selector.on_relay(int(msg.relayed_by), cv.position_of(msg.relayer_position),
                                    command, self._now())

    def _on_neighbour_status(self, msg: AgentStatus) -> None:
        self.core.neighbours.heard(int(msg.agent), cv.position_of(msg.position), self._now())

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
        self._log_refusals(self._now())  # the refusals since the last line, if any
        report = self.core.report(self._now())
        self._status_pub.publish(cv.status_message(report, self.get_clock().now().to_msg()))


def main(args: list[str] | None = None) -> int:
    return run_node(AgentNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
