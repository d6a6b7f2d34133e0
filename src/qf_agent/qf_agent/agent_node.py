"""Agent node ``/formation{F}/quad{i}/agent``: one quadcopter's on-board controller.

A node-clock timer runs the control period (:mod:`qf_agent.agent_core`) on the commands
the signature gate admits (:mod:`qf_core.signing`), relays and reports (lockstep too).
"""

from __future__ import annotations

from typing import Any, Final

import numpy as np
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter

from qf_common.lockstep import NodeInputs
from qf_common.node_clock import HostClockNode
from qf_core.links import change_cuts
from qf_core.names import quad_topic
from qf_core.signing import Sealed, node_keys
from qf_interfaces.msg import AgentStatus, CommandRelay, ControlInput, VirtualLeaderCommand
from qf_ros.cdr import CdrError
from qf_ros.lifecycle import run_node
from qf_ros.parameters import declare_settings
from qf_ros.qos import COMMAND_QOS, CONTROL_QOS, ODOMETRY_QOS, RELIABLE_ODOMETRY_QOS, STATUS_QOS

from . import conversions as cv
from . import input_checks as checks
from .agent_core import UPLINK, AgentCore
from .settings import AgentSettings

LOG_THROTTLE: Final = 1.0  # [s] between two logs of one repeated refusal


class AgentNode(HostClockNode):
    """On-board controller of one quadcopter."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("agent", **kwargs)
        s = self.settings = declare_settings(self, AgentSettings)
        self._cut_relays: frozenset[int] = frozenset()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        keys = node_keys(s.key_file, s.public_keys, s.trusted, s.signing, f"quad{s.agent}")
        self.core = AgentCore(s, keys)  # refuses a bad design with the reason
        f, i = s.formation, s.agent
        self._control_pub = self.create_publisher(ControlInput, quad_topic(f, i, "control"),
                                                  CONTROL_QOS)  # CDR bytes of self._control
        self._control = cv.ControlWriter(i)
        self._status_pub = self.create_publisher(AgentStatus, quad_topic(f, i, "status"),
                                                 STATUS_QOS)
        self._relay_pub = self.create_publisher(CommandRelay, quad_topic(f, i, "relay"),
                                                COMMAND_QOS)
        self._inputs = NodeInputs(self, s.lockstep)
        self._odometry_ns = -1  # stamp of the latest odometry [ns]
        # inputs before odometry: within one wait rclpy takes them in creation order
        inputs = [self.create_subscription(VirtualLeaderCommand, quad_topic(f, i, "uplink"),
                                           self._inputs.callback(0, self._on_uplink), COMMAND_QOS)]
        inputs += [self.create_subscription(CommandRelay, quad_topic(f, n, "relay"),
                                            self._inputs.callback(1, self._on_relay), COMMAND_QOS)
                   for n in sorted(s.neighbours)]
        inputs += [self.create_subscription(AgentStatus, f"{namespace}/status",
                                            self._inputs.callback(2, self._on_neighbour_status),
                                            STATUS_QOS)
                   for namespace in s.watched]
        inputs.append(self.create_subscription(  # CDR bytes, decoded by qf_ros.cdr
            Odometry, quad_topic(f, i, "odom"), self._on_odometry,
            RELIABLE_ODOMETRY_QOS if s.lockstep else ODOMETRY_QOS, raw=True))
        self.create_timer(self.core.period, self._control_step)
        self.create_timer(1.0 / s.status_rate, self._publish_status)
        self._inputs.take_part(inputs)  # last: acknowledges after the other timers
        self.get_logger().info(f"quad{i}: {s.scheme}, offset {list(s.formation_offset)} m, "
                               f"relays from {sorted(s.neighbours) or 'nobody'}, "
                               f"design: {self.core.design_summary}")
        if keys is None:
            self.get_logger().warning(f"quad{i}: signing:=false: accepting UNSIGNED commands")

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for param in params:
            if param.name == "cut_relays_from":
                change, log = change_cuts(self._cut_relays, param.value), self.get_logger()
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

    def _on_odometry(self, data: bytes) -> None:
        try:
            state, stamp_ns = cv.state_from_odometry_bytes(data)
        except CdrError as error:
            return self._refuse("odom", f"malformed bytes: {error}")
        if (problem := checks.state_problem(state)) is not None:
            return self._refuse("odom", problem)
        self.core.on_odometry(state, self._now())
        self._odometry_ns = stamp_ns

    def _admitted(self, msg: VirtualLeaderCommand, now: float, channel: object,
                  relay: Sealed | None = None) -> bool:
        """Whether the gate lets ``msg`` (and its relay) through; refusals: counted, logged."""
        if self.core.gate.admit(cv.signed_command(msg), now, channel, relay) is None:
            return True
        self._log_refusals(now)
        return False

    def _log_refusals(self, now: float) -> None:
        for line in self.core.warning_lines(now):  # one call site: always a warning
            self.get_logger().warning(line)

    def _on_uplink(self, msg: VirtualLeaderCommand, now: float) -> None:
        if not self._admitted(msg, now, UPLINK):
            return
        try:
            command = self.core.local(cv.command_from_message(msg, self.settings.agent))
            problem = checks.command_problem(command, int(msg.formation),
                                             self.settings.formation)
        except ValueError as error:
            problem = str(error)
        if problem is not None:
            self._refuse("uplink", problem)
            return
        position = self.core.on_uplink(command, now)
        if position is not None:
            self._relay_pub.publish(cv.relay_message(
                msg, self.core.agent, position, self.get_clock().now().to_msg(), self.core.signer))

    def _on_relay(self, msg: CommandRelay, now: float) -> None:
        if msg.relayed_by in self._cut_relays:
            return  # the link drops it: it never reaches source selection
        if not self._admitted(msg.command, now, int(msg.relayed_by), cv.sealed_relay(msg)):
            return  # the relayer's and the station's signatures: neither can be altered
        try:
            command = self.core.local(cv.command_from_message(msg.command, self.settings.agent))
        except ValueError as error:
            self._refuse("relay", f"from quad{msg.relayed_by}: {error}")
            return
        relayer = cv.position_of(msg.relayer_position)
        problem = checks.relay_problem(int(msg.relayed_by), relayer, command,
                                       int(msg.command.formation), self.settings.neighbours,
                                       self.settings.formation)
        if problem is not None:
            self._refuse("relay", problem)
            return
        self.core.selector.on_relay(int(msg.relayed_by), relayer, command, now)

    def _on_neighbour_status(self, msg: AgentStatus, now: float) -> None:
        position = cv.position_of(msg.position)
        if np.all(np.isnan(position)):
            return  # NaN: the neighbour has no odometry yet (AgentStatus.position)
        problem = checks.neighbour_problem(int(msg.agent), int(msg.formation), position,
                                           self.settings.formation, self.settings.watched)
        if problem is not None:
            self._refuse("neighbour status", problem)
            return
        self.core.neighbours.heard(int(msg.agent), position, now)

    def _control_step(self) -> None:
        self._inputs.release()
        now_ns = self.get_clock().now().nanoseconds
        log, agent = self.get_logger(), self.settings.agent
        if self._inputs.inbox is not None and self._odometry_ns not in (now_ns, -1):
            log.error(f"quad{agent}: lockstep: odometry stamped {self._odometry_ns} ns at tick "
                      f"{now_ns} ns (sim time is exact)", throttle_duration_sec=LOG_THROTTLE)
        if self._control_pub.get_subscription_count() == 0:
            return  # no plant listens yet (a restart): a law run now would wind up for nobody
        period = self.core.step(now_ns * 1e-9)
        if period is None:
            return  # no fresh odometry: nothing to control on
        warnings, notes = period.log_lines(agent)
        for text in warnings:  # one severity per call site, or rclpy raises
            log.warning(text)
        for text in notes:
            log.info(text)
        if period.refused is not None:
            log.error(f"quad{agent}: control step refused: {period.refused}",
                      throttle_duration_sec=LOG_THROTTLE)
        if period.control is not None:
            self._control_pub.publish(self._control.encode(period.control, now_ns))

    def _publish_status(self) -> None:
        self._inputs.release()
        self._log_refusals(self._now())  # the refusals since the last line, if any
        report = self.core.report(self._now())
        self._status_pub.publish(cv.status_message(report, self.get_clock().now().to_msg()))


def main(args: list[str] | None = None) -> int:
    return run_node(AgentNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
