"""Agent node ``/formation{F}/quad{i}/agent``: one quadcopter's on-board controller.

On each odometry message (at most at ``control_rate``) it lets the failover core pick
the command source (own uplink, a neighbour's relay, or none), turns the
command into the tracked reference (virtual leader + formation offset) and
runs the LQR PI law of its scheme (servomechanism or explicit model following,
one implementation). It relays direct commands to its neighbours at
``relay_rate``, and publishes its status. Time comes from the node clock (sim time works).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import (
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from qf_common.lifecycle import run_node
from qf_common.names import quad_topic
from qf_common.parameters import float_range, int_range
from qf_common.qos import COMMAND_QOS, CONTROL_QOS, ODOMETRY_QOS, STATUS_QOS
from qf_interfaces.msg import AgentStatus, CommandRelay, VirtualLeaderCommand
from qf_model import QuadcopterParameters, linear_model

from . import conversions as cv
from .control import lqr_pi
from .failover.source_selection import Command, SourceSelectionConfig, SourceSelector
from .guidance import SlotGuidance

CONTROL_PERIOD_SLACK = 0.5  # odometry arrives in bursts: only drop near-duplicates
RELAY_PERIOD_SLACK = 0.9  # a command up to 10 % early is still relayed


class AgentNode(Node):
    """On-board controller of one quadcopter."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("agent", **kwargs)
        d = ParameterDescriptor
        p = self.declare_parameter
        self.formation = int(p("formation", 1, d(description="formation number", read_only=True,
                                                 integer_range=int_range(1, 1000))).value)
        self.agent = int(p("agent", 1, d(description="quadcopter number (global)", read_only=True,
                                         integer_range=int_range(1, 100000))).value)
        self.scheme = str(p("scheme", "servo", d(
            description="control scheme: servo (LQR PI servomechanism) or model_following",
            read_only=True)).value)
        mass = float(p("mass", 2.0, d(description="mass [kg]", read_only=True,
                                      floating_point_range=float_range(0.05, 100.0))).value)
        offset = list(p("formation_offset", [0.0, 0.0, 0.0], d(
            description="separation from the virtual leader [m; world]", read_only=True)).value)
        control_rate = float(p("control_rate", 100.0, d(
            description="highest control rate [Hz]; the control runs on each odometry message",
            read_only=True, floating_point_range=float_range(10.0, 1000.0))).value)
        relay_rate = float(p("relay_rate", 10.0, d(
            description="rate at which direct commands are relayed to the neighbours [Hz]",
            read_only=True, floating_point_range=float_range(0.5, 200.0))).value)
        status_rate = float(p("status_rate", 10.0, d(
            description="status rate [Hz]", read_only=True,
            floating_point_range=float_range(0.5, 200.0))).value)
        q_integral = list(p("q_integral", list(lqr_pi.DEFAULT_Q_INTEGRAL), d(
            description="LQR weights on the tracking-error rate, eq. 14 (Q on w = [e_y dot, X dot]) [x y z yaw]",
            read_only=True)).value)
        q_plant = list(p("q_plant", list(lqr_pi.DEFAULT_Q_PLANT), d(
            description="LQR weights on the plant state (12, paper order)", read_only=True)).value)
        q_reference = list(p("q_reference", [float(lqr_pi.DEFAULT_Q_REFERENCE)], d(
            description="LQR weights on the reference-model state; one value is broadcast",
            read_only=True)).value)
        r_control = list(p("r_control", list(lqr_pi.DEFAULT_R_CONTROL), d(
            description="LQR weights on the control rate, eq. 14 (R on v = U dot) [thrust tau_yaw tau_pitch tau_roll]",
            read_only=True)).value)
        poles = list(p("reference_poles", list(lqr_pi.DEFAULT_REFERENCE_POLES), d(
            description="reference-model poles per tracked output [rad/s] (model_following)",
            read_only=True)).value)
        self.relay_neighbours = [int(n) for n in p("relay_neighbours", [0], d(
            description="agents whose relays this agent accepts (0: none)",
            read_only=True)).value if int(n) > 0]
        watched = [str(n) for n in p("watch_namespaces", [""], d(
            description="namespaces (/formationF/quadN) of agents whose status gives "
                        "the nearest-neighbour distance", read_only=True)).value if n]
        selection = SourceSelectionConfig(
            uplink_timeout=float(p("uplink_timeout", 0.5, d(
                description="direct link stale after this long without a command [s]",
                floating_point_range=float_range(0.01, 60.0))).value),
            relay_timeout=float(p("relay_timeout", 0.5, d(
                description="relay stale after this long without a message [s]",
                floating_point_range=float_range(0.01, 60.0))).value),
            relay_command_max_age=float(p("relay_command_max_age", 1.0, d(
                description="a relayed command older than this is refused [s]",
                floating_point_range=float_range(0.01, 60.0))).value),
            neighbours=frozenset(self.relay_neighbours),
            delta=float(p("neighbour_range", 150.0, d(
                description="metric neighbour range delta, eq. 1 [m]",
                floating_point_range=float_range(0.1, 1e6))).value),
            recover_hold=float(p("recover_hold", 1.0, d(
                description="direct link must stay fresh this long before switching back [s]",
                floating_point_range=float_range(0.0, 60.0))).value),
            land_timeout=float(p("land_timeout", 5.0, d(
                description="with no source for this long the agent lands [s]",
                floating_point_range=float_range(0.1, 600.0))).value),
        )
        p("cut_relays_from", [0], d(
            description="relay links cut (fault injection): relays from these agents are dropped"))
        self._cut_relays: set[int] = set()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        landing_rate = float(p("landing_rate", 0.5, d(
            description="descent speed when landing [m/s]",
            floating_point_range=float_range(0.05, 5.0))).value)

        # refuse to start on a bad design, with the reason (rank tests, Q/R, Hurwitz)
        self.quad = QuadcopterParameters(mass=mass)
        self.controller = lqr_pi.make_controller(
            self.scheme,
            linear_model(self.quad),
            q_integral=q_integral,
            q_plant=q_plant,
            q_reference=q_reference[0] if len(q_reference) == 1 else q_reference,
            r_control=r_control,
            reference_poles=poles if self.scheme == "model_following" else None,
        )
        self.selector = SourceSelector(selection)
        self.guidance = SlotGuidance(offset, self.quad.ground_height, landing_rate)

        self._state: np.ndarray | None = None
        self._last_control_time: float | None = None
        self._controller_running = False
        self._control = np.zeros(4)
        self._mode = "waiting"
        self._source = "none"
        self._selection_age = math.nan
        self._command: Command | None = None
        self._slot: np.ndarray | None = None
        self._neighbours: dict[int, tuple[float, np.ndarray]] = {}

        f, i = self.formation, self.agent
        self._control_pub = self.create_publisher(cv.ControlInput, quad_topic(f, i, "control"), CONTROL_QOS)
        self._status_pub = self.create_publisher(AgentStatus, quad_topic(f, i, "status"), STATUS_QOS)
        self._relay_pub = self.create_publisher(CommandRelay, quad_topic(f, i, "relay"), COMMAND_QOS)
        self.create_subscription(Odometry, quad_topic(f, i, "odom"), self._on_odometry, ODOMETRY_QOS)
        self.create_subscription(VirtualLeaderCommand, quad_topic(f, i, "uplink"), self._on_uplink,
                                 COMMAND_QOS)
        for n in self.relay_neighbours:
            self.create_subscription(CommandRelay, quad_topic(f, n, "relay"), self._on_relay, COMMAND_QOS)
        for namespace in watched:
            self.create_subscription(AgentStatus, f"{namespace}/status", self._on_neighbour_status,
                                     STATUS_QOS)
        # Control runs when a new measurement arrives (no timer sampling the
        # latest odometry: one period less delay, a third fewer callbacks),
        # at most at control_rate.
        self._min_control_period = CONTROL_PERIOD_SLACK / control_rate
        self._min_relay_period = RELAY_PERIOD_SLACK / relay_rate
        self._last_relay: float | None = None
        self.create_timer(1.0 / status_rate, self._publish_status)
        self.get_logger().info(
            f"quad{i}: {self.scheme}, offset {offset} m, {control_rate:g} Hz, "
            f"relays from {self.relay_neighbours or 'nobody'}"
        )

    # -- inputs ---------------------------------------------------------------
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for param in params:
            if param.name == "cut_relays_from":
                new = {int(v) for v in param.value if int(v) > 0}
                for agent in sorted(new - self._cut_relays):
                    self.get_logger().warning(f"quad{self.agent}: relay link from quad{agent} cut")
                for agent in sorted(self._cut_relays - new):
                    self.get_logger().info(f"quad{self.agent}: relay link from quad{agent} restored")
                self._cut_relays = new
        return SetParametersResult(successful=True)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_odometry(self, msg: Odometry) -> None:
        state = cv.state_from_odometry(msg)
        if not cv.all_finite(state):
            self.get_logger().error(f"quad{self.agent}: refused non-finite odometry",
                                    throttle_duration_sec=1.0)
            return
        self._state = state
        now = self._now()
        if self._last_control_time is None or now - self._last_control_time >= self._min_control_period:
            self._control_step(now)

    def _on_uplink(self, msg: VirtualLeaderCommand) -> None:
        now = self._now()
        try:
            command = cv.command_from_message(msg)
        except ValueError as error:
            self.get_logger().error(f"quad{self.agent}: refused uplink command: {error}",
                                    throttle_duration_sec=1.0)
            return
        self.selector.on_direct(command, now)
        relay_due = self._last_relay is None or now - self._last_relay >= self._min_relay_period
        if relay_due and self._state is not None and self.selector.should_relay(now):
            self._last_relay = now
            self._relay_pub.publish(cv.relay_message(msg, self.agent, self._state[[0, 2, 4]],
                                                     self.get_clock().now().to_msg()))

    def _on_relay(self, msg: CommandRelay) -> None:
        if msg.relayed_by in self._cut_relays:
            return  # the link drops it: it never reaches source selection
        try:
            command = cv.command_from_message(msg.command)
        except ValueError as error:
            self.get_logger().error(f"quad{self.agent}: refused relay from quad{msg.relayed_by}: {error}",
                                    throttle_duration_sec=1.0)
            return
        self.selector.on_relay(int(msg.relayed_by), cv.position_of(msg.relayer_position), command,
                               self._now())

    def _on_neighbour_status(self, msg: AgentStatus) -> None:
        if msg.agent != self.agent:
            self._neighbours[int(msg.agent)] = (self._now(), cv.position_of(msg.position))

    # -- control --------------------------------------------------------------
    def _control_step(self, now: float) -> None:
        if self._state is None:
            return
        dt = 0.0 if self._last_control_time is None else min(now - self._last_control_time, 0.1)
        self._last_control_time = now
        position = self._state[[0, 2, 4]]
        selection = self.selector.select(now, position)
        if selection.switched is not None:
            t = selection.switched
            text = f"quad{self.agent}: command source {t.from_source} -> {t.to_source} ({t.reason})"
            if t.to_source == "none":
                self.get_logger().warning(text)
            else:
                self.get_logger().info(text)
        guidance = self.guidance.update(selection.mode, selection.command, position, dt)
        if guidance.mode != self._mode:
            self.get_logger().info(f"quad{self.agent}: mode {self._mode} -> {guidance.mode}")
        self._mode, self._source = guidance.mode, selection.source
        self._selection_age, self._command, self._slot = (
            selection.command_age, selection.command, guidance.commanded_slot)
        if guidance.reference is None:
            self._controller_running = False
            if guidance.mode == "landed":
                self._publish_control(np.array([-self.quad.mass * self.quad.gravity, 0.0, 0.0, 0.0]))
            return  # waiting: no control yet, the plant stays in its failsafe on the ground
        try:
            if not self._controller_running:
                self.controller.reset(self._state, guidance.reference)
                self._controller_running = True
            if dt > 0.0:
                control = self.controller.update(self._state, guidance.reference, dt)
            else:  # first period after a (re)start: the bumpless control, nothing to integrate
                control = self.controller.control(self._state)
        except ValueError as error:
            self.get_logger().error(f"quad{self.agent}: control step refused: {error}",
                                    throttle_duration_sec=1.0)
            self._controller_running = False
            return
        self._publish_control(control)

    def _publish_control(self, control: np.ndarray) -> None:
        self._control = control
        self._control_pub.publish(cv.control_message(control, self.get_clock().now().to_msg()))

    # -- status ---------------------------------------------------------------
    def _publish_status(self) -> None:
        now = self._now()
        msg = AgentStatus()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = "world"
        msg.agent, msg.formation, msg.scheme = self.agent, self.formation, self.scheme
        msg.command_source, msg.mode = self._source, self._mode
        msg.command_age = float(self._selection_age)
        if self._command is not None:
            msg.station, msg.phase = self._command.station, self._command.phase
        position = self._state[[0, 2, 4]] if self._state is not None else np.full(3, math.nan)
        msg.position = cv.point(position)
        msg.yaw = float(self._state[6]) if self._state is not None else math.nan
        if self._slot is not None:
            msg.commanded_position = cv.point(self._slot)
            msg.formation_error = cv.vector(position - self._slot[:3])
        if self._controller_running:
            reference = self.controller.reference_output
            msg.reference = cv.point(reference)
            msg.tracking_error = cv.vector(position - reference[:3])
        elif self._slot is not None:
            msg.reference = cv.point(self._slot)
        msg.control_effort = float(np.linalg.norm(self._control))
        nearest, distance = 0, math.nan
        for agent, (heard, other) in self._neighbours.items():
            if now - heard <= 1.0:
                dist = float(np.linalg.norm(other - position))
                if not dist >= distance:  # also true while distance is NaN
                    nearest, distance = agent, dist
        msg.nearest_neighbour, msg.nearest_neighbour_distance = nearest, distance
        self._status_pub.publish(msg)


def main(args: list[str] | None = None) -> int:
    return run_node(AgentNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
