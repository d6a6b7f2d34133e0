"""Plant node ``/formation{F}/quad{i}/plant``: one simulated quadcopter.

It integrates the paper's nonlinear model (eq. 2; the hover linearisation with
``model:=linear``) with fixed-step RK4, publishes ``odom`` at ``publish_rate``
and applies the latest ``control`` (zero-order hold).

Safe behaviour when control stops: when no valid ControlInput arrived for
``control_timeout`` seconds (agent dead, link down, NaN), the plant's own
failsafe takes over: it levels the attitude and descends at
``failsafe_descent_rate`` until it touches the ground, then cuts the motors.
It hands back to the agent as soon as valid control arrives again.

Time comes from the node clock, so the plant runs on sim time too: each tick
advances the model by the clock time elapsed since the last tick.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from qf_common.checks import all_finite
from qf_common.lifecycle import run_node
from qf_common.names import quad_topic
from qf_common.parameters import float_range, int_range
from qf_common.qos import CONTROL_QOS, ODOMETRY_QOS
from qf_interfaces.msg import ControlInput
from qf_model import N_CONTROLS, N_STATES, PSI, QuadcopterParameters, X, Y, Z

from .conversions import control_from_message, odometry_from_state
from .simulator import DEFAULT_INTEGRATION_STEP, PlantSimulator, failsafe_control


class PlantNode(Node):
    """Simulated plant of one quadcopter."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("plant", **kwargs)
        p = self.declare_parameter
        self.formation = int(
            p("formation", 1, ParameterDescriptor(
                description="formation number", read_only=True,
                integer_range=int_range(1, 1000))).value
        )
        self.agent = int(
            p("agent", 1, ParameterDescriptor(
                description="quadcopter number (global)", read_only=True,
                integer_range=int_range(1, 100000))).value
        )
        mass = p("mass", 2.0, ParameterDescriptor(
            description="mass [kg] (paper: 2 kg formation 1, 3 kg formation 2)",
            read_only=True, floating_point_range=float_range(0.05, 100.0))).value
        initial_position = list(p("initial_position", [0.0, 0.0, 0.0], ParameterDescriptor(
            description="initial position [m; world ENU]", read_only=True)).value)
        initial_yaw = p("initial_yaw", 0.0, ParameterDescriptor(
            description="initial yaw [rad]", read_only=True,
            floating_point_range=float_range(-3.2, 3.2))).value
        model = p("model", "nonlinear", ParameterDescriptor(
            description="plant model: nonlinear (eq. 2) or linear (hover linearisation)",
            read_only=True)).value
        step = p("integration_step", DEFAULT_INTEGRATION_STEP, ParameterDescriptor(
            description="fixed RK4 step [s]", read_only=True,
            floating_point_range=float_range(1e-4, 0.01))).value
        rate = p("publish_rate", 100.0, ParameterDescriptor(
            description="odometry rate, also the integration tick [Hz]", read_only=True,
            floating_point_range=float_range(1.0, 1000.0))).value
        self.control_timeout = p("control_timeout", 0.5, ParameterDescriptor(
            description="no valid control for this long engages the failsafe [s]",
            floating_point_range=float_range(0.01, 10.0))).value
        self.descent_rate = p("failsafe_descent_rate", 0.5, ParameterDescriptor(
            description="failsafe descent speed [m/s]",
            floating_point_range=float_range(0.05, 5.0))).value

        if len(initial_position) != 3 or not all_finite(np.array(initial_position, dtype=float)):
            raise ValueError(
                f"plant quad{self.agent}: initial_position: expected 3 finite numbers [m], "
                f"found {initial_position}"
            )
        self.params = QuadcopterParameters(mass=float(mass))
        state = np.zeros(N_STATES)
        state[[X, Y, Z]] = initial_position
        state[PSI] = initial_yaw
        self.sim = PlantSimulator(self.params, state, model=str(model), step=float(step))

        self._control = np.zeros(N_CONTROLS)
        self._control_time: float | None = None
        self._failsafe = True  # until the agent sends its first control
        self._last_tick = self._now()

        self._odom_pub = self.create_publisher(
            Odometry, quad_topic(self.formation, self.agent, "odom"), ODOMETRY_QOS
        )
        self.create_subscription(
            ControlInput, quad_topic(self.formation, self.agent, "control"), self._on_control,
            CONTROL_QOS,
        )
        self.create_timer(1.0 / float(rate), self._tick)
        self.get_logger().info(
            f"quad{self.agent}: {model} model, m = {mass} kg, at {initial_position} m, "
            f"{rate:g} Hz odometry, RK4 step {step:g} s"
        )

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_control(self, msg: ControlInput) -> None:
        control = control_from_message(msg)
        if not all_finite(control):
            self.get_logger().error(
                f"quad{self.agent}: refused non-finite control {control.tolist()}",
                throttle_duration_sec=1.0,
            )
            return
        self._control = control
        self._control_time = self._now()

    def _tick(self) -> None:
        now = self._now()
        elapsed = now - self._last_tick
        self._last_tick = now
        if elapsed <= 0.0:
            return  # sim clock paused or jumped back
        stale = self._control_time is None or now - self._control_time > self.control_timeout
        if stale != self._failsafe:
            self._failsafe = stale
            if stale:
                self.get_logger().warning(
                    f"quad{self.agent}: no valid control for {self.control_timeout:g} s: "
                    "failsafe (level, descend, motors off on the ground)"
                )
            else:
                self.get_logger().info(f"quad{self.agent}: control received, agent in command")
        if stale:
            control = failsafe_control(self.sim.state, self.params, self.descent_rate)
        else:
            control = self._control
        # long gaps (a stalled process) are integrated with the held control
        state = self.sim.advance(control, min(elapsed, 1.0))
        self._odom_pub.publish(
            odometry_from_state(state, self.get_clock().now().to_msg(), self.agent)
        )


def main(args: list[str] | None = None) -> int:
    return run_node(PlantNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
