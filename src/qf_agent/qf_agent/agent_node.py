"""Agent node ``/formation{F}/quad{i}/agent``: one quadcopter's on-board controller.

A node-clock timer runs the control period (:mod:`qf_agent.agent_core`) on the commands
the signature gate admits (:mod:`qf_agent.agent_inputs`), relays and reports (lockstep too).
"""

from __future__ import annotations

from typing import Any

from nav_msgs.msg import Odometry

from qf_core.names import quad_topic
from qf_core.signing import node_keys
from qf_interfaces.msg import AgentStatus, ControlInput
from qf_lockstep.node_clock import HostClockNode
from qf_lockstep.node_side import NodeInputs
from qf_ros.cdr import CdrError
from qf_ros.lifecycle import run_node
from qf_ros.parameters import declare_settings
from qf_ros.qos import CONTROL_QOS, ODOMETRY_QOS, RELIABLE_ODOMETRY_QOS, STATUS_QOS

from . import conversions as cv
from . import input_checks as checks
from .agent_core import AgentCore
from .agent_inputs import LOG_THROTTLE, AgentInputs
from .settings import AgentSettings


class AgentNode(HostClockNode):
    """On-board controller of one quadcopter."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("agent", **kwargs)
        s = self.settings = declare_settings(self, AgentSettings)
        keys = node_keys(s.key_file, s.public_keys, s.trusted, s.signing, f"quad{s.agent}")
        self.core = AgentCore(s, keys)  # refuses a bad design with the reason
        f, i = s.formation, s.agent
        self._control_pub = self.create_publisher(ControlInput, quad_topic(f, i, "control"),
                                                  CONTROL_QOS)  # CDR bytes of self._control
        self._control = cv.ControlWriter(i)
        self._status_pub = self.create_publisher(AgentStatus, quad_topic(f, i, "status"),
                                                 STATUS_QOS)
        self._inputs = NodeInputs(self, s.lockstep)
        self._odometry_ns = -1  # stamp of the latest odometry [ns]
        # inputs before odometry: within one wait rclpy takes them in creation order
        self._commands = AgentInputs(self, self.core, s, self._inputs)
        self.add_on_set_parameters_callback(self._commands.on_set_parameters)
        inputs = [*self._commands.subscriptions, self.create_subscription(  # CDR bytes
            Odometry, s.subscriptions().odometry, self._on_odometry,
            RELIABLE_ODOMETRY_QOS if s.lockstep else ODOMETRY_QOS, raw=True)]
        self.create_timer(self.core.period, self._control_step)
        self.create_timer(1.0 / s.status_rate, self._publish_status)
        self._inputs.take_part(inputs)  # last: acknowledges after the other timers
        self.get_logger().info(f"quad{i}: {s.scheme}, offset {list(s.formation_offset)} m, "
                               f"relays from {sorted(s.neighbours) or 'nobody'}, "
                               f"design: {self.core.design_summary}")
        if keys is None:
            self.get_logger().warning(f"quad{i}: signing:=false: accepting UNSIGNED commands")

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_odometry(self, data: bytes) -> None:
        try:
            state, stamp_ns = cv.state_from_odometry_bytes(data)
        except CdrError as error:
            return self._commands.refuse("odom", f"malformed bytes: {error}")
        if (problem := checks.state_problem(state)) is not None:
            return self._commands.refuse("odom", problem)
        self.core.on_odometry(state, self._now())
        self._odometry_ns = stamp_ns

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
        self._commands.log_refusals(self._now())  # the refusals since the last line, if any
        report = self.core.report(self._now())
        self._status_pub.publish(cv.status_message(report, self.get_clock().now().to_msg()))


def main(args: list[str] | None = None) -> int:
    return run_node(AgentNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
