"""Plant node ``/formation{F}/quad{i}/plant``: one simulated quadcopter.

It integrates eq. 2 (or its hover linearisation, ``model:=linear``) with fixed-step
RK4, publishes ``odom`` at ``publish_rate`` (and its pose on ``/tf`` every
``tf_every()``-th time, about ``tf_rate``) and holds the latest ``control`` that
:mod:`qf_plant_sim.control_gate` takes (refused: NaN, absurd, another quadcopter's).
With no valid control for ``control_timeout`` (agent dead, link down, NaN) its
own failsafe (:mod:`qf_plant_sim.failsafe`) holds the height and brakes
horizontally, and after ``failsafe_hold_time`` descends at
``failsafe_descent_rate`` and cuts the motors on the ground; once the state has
left the mission's geofence it lands at once. Valid control hands it back to the
agent (the fence: never).

One time path: each step integrates the model from its own time to the step's
end and publishes odometry stamped with that end (:meth:`PlantNode.step_to`). On
the wall clock a timer of the node clock calls it with the time now; in lockstep
(``run_mission.py --clock lockstep``) its process calls it with the end of every
lockstep step, before the agents tick (:mod:`qf_lockstep.node_side`), and the
plant acknowledges the step.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rosgraph_msgs.msg import Clock

from qf_core.stamps import nanoseconds
from qf_core.vocabulary import PlantControl
from qf_interfaces.msg import ControlInput
from qf_lockstep.node_clock import HostClockNode
from qf_lockstep.node_side import LockstepParticipant
from qf_lockstep.protocol import STEP_PHASE
from qf_mission.geofence import fence_from_parameters
from qf_model import N_CONTROLS, QuadcopterParameters
from qf_ros.cdr import CdrError
from qf_ros.lifecycle import run_node
from qf_ros.parameters import declare_settings
from qf_ros.qos import CONTROL_QOS

from .control_gate import ControlGate, Refusal
from .conversions import control_from_bytes, step_end
from .disturbance import Disturbances
from .failsafe import PlantFailsafe
from .plant_outputs import PlantOutputs
from .settings import PlantSettings
from .simulator import PlantSimulator


class PlantNode(HostClockNode):
    """Simulated plant of one quadcopter."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("plant", **kwargs)
        s = declare_settings(self, PlantSettings)
        self.formation, self.agent = s.formation, s.agent
        state = s.initial_state()  # refuses a position that is not 3 finite numbers
        self.params = QuadcopterParameters(mass=float(s.mass))
        self.geofence = fence_from_parameters(s.geofence_shape, s.geofence_bounds,
                                              s.geofence_ceiling, self.params.ground_height)
        self.failsafe = PlantFailsafe(self.agent, self.params, s.control_timeout,
                                      s.failsafe_hold_time, s.failsafe_descent_rate)
        self.sim = PlantSimulator(self.params, state, model=str(s.model),
                                  step=float(s.integration_step))
        self.disturbances = Disturbances(s.disturbance(), 1.0 / float(s.publish_rate), self.agent)

        self._gate = ControlGate(self.agent, self.params)  # NaN, absurd, another quad's
        self._control = np.zeros(N_CONTROLS)
        self._state_ns = self.get_clock().now().nanoseconds  # the model's time [ns]

        self._outputs = PlantOutputs(self, s)  # odom and, decimated, /tf
        control_sub = self.create_subscription(
            ControlInput, s.subscriptions().control, self._on_control,
            CONTROL_QOS, raw=True,
        )
        if s.lockstep:  # the process steps it (and it acknowledges each step)
            self._participant = LockstepParticipant(self, [control_sub], phase=STEP_PHASE)
            self.process_lockstep.subscribe_steps(self, self._on_step, [control_sub])
        else:
            self.create_timer(1.0 / float(s.publish_rate), self._tick)
        self.get_logger().info(s.summary())

    def _on_control(self, data: bytes) -> None:
        try:
            control, frame_id, _ = control_from_bytes(data)
        except CdrError as error:
            refusal: Refusal | None = self._gate.malformed(str(error))
        else:
            refusal = self._gate.check(control, frame_id)
        if refusal is not None:  # dropped: the last valid control (or the failsafe) goes on
            self.get_logger().error(f"quad{self.agent}: refused control ({refusal.count} so "
                                    f"far): {refusal.reason}", throttle_duration_sec=1.0)
            return
        self._control = control
        # received at the model's time, not the clock's: in lockstep a process on
        # another core may not have taken the agent's tick yet when the control arrives
        self.failsafe.on_control(self._state_ns * 1e-9)

    def _tick(self) -> None:
        self.step_to(self.get_clock().now().nanoseconds)

    def _on_step(self, msg: Clock) -> None:
        """Lockstep: step to t_k + h and acknowledge it (a repeated step only acknowledges)."""
        stamp = step_end(msg)
        self.step_to(nanoseconds(stamp))
        self._participant.ack(stamp)

    def step_to(self, end_ns: int) -> None:
        """Integrate [model time, ``end_ns``] [ns], publish odometry(``end_ns``)."""
        if end_ns <= self._state_ns:
            return  # sim clock paused or jumped back, or a step repeated
        start, elapsed = self._state_ns * 1e-9, (end_ns - self._state_ns) * 1e-9
        self._state_ns = end_ns
        self._advance(start + elapsed, elapsed)
        self._publish(end_ns)

    def _publish(self, stamp_ns: int) -> None:
        """Odometry (and /tf) of the measured state, stamped ``stamp_ns`` [ns]."""
        self._outputs.publish(self.disturbances.measured(self.sim.state), stamp_ns)

    def _advance(self, now: float, elapsed: float) -> None:
        """Integrate the ``elapsed`` [s] up to ``now`` [s] with the agent's or the failsafe
        control (whose is decided at ``now``)."""
        switch = self.failsafe.update(now, self.sim.state)
        if switch is not None and switch.to == PlantControl.AGENT:
            self.get_logger().info(switch.line)
        elif switch is not None:  # into the failsafe: one call site, one severity
            self.get_logger().warning(switch.line)
        agent = self.failsafe.mode == PlantControl.AGENT
        control = self._control if agent else self.failsafe.control(self.sim.state)
        # long gaps (a stalled process) are integrated with the held control
        state = self.sim.advance(control, min(elapsed, 1.0), self.disturbances.wind(),
                                 self.disturbances.drag_coefficient)
        breach = self.failsafe.check_fence(self.geofence, state)
        if breach is not None:
            self.get_logger().error(breach)


def main(args: list[str] | None = None) -> int:
    return run_node(PlantNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
