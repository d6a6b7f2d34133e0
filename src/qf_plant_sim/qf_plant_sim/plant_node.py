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

Time comes from the node clock: each tick advances the model by the clock time
elapsed since the last one. With ``lockstep`` (``run_mission.py --clock
lockstep``, :mod:`qf_lockstep.node_side`) it integrates one step per
``/lockstep/step``, publishes odometry stamped with the step's end and
acknowledges it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rosgraph_msgs.msg import Clock

from qf_core.stamps import nanoseconds
from qf_core.vocabulary import PlantControl
from qf_interfaces.msg import ControlInput
from qf_lockstep.node_clock import HostClockNode
from qf_lockstep.node_side import LockstepParticipant, subscribe_steps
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
        self._last_tick = self._now()
        self._lockstep = s.lockstep

        self._outputs = PlantOutputs(self, s)  # odom and, decimated, /tf
        control_sub = self.create_subscription(
            ControlInput, s.subscriptions().control, self._on_control,
            CONTROL_QOS, raw=True,
        )
        if s.lockstep:
            self._state_ns = 0  # the model's time [ns; sim time]
            self._participant = LockstepParticipant(self, [control_sub], phase=STEP_PHASE)
            subscribe_steps(self, self._on_step, [control_sub])
        else:
            self.create_timer(1.0 / float(s.publish_rate), self._tick)
        self.get_logger().info(s.summary())

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_control(self, data: bytes) -> None:
        try:
            control, frame_id, stamp_ns = control_from_bytes(data)
        except CdrError as error:
            refusal: Refusal | None = self._gate.malformed(str(error))
        else:
            refusal = self._gate.check(control, frame_id)
        if refusal is not None:  # dropped: the last valid control (or the failsafe) goes on
            self.get_logger().error(f"quad{self.agent}: refused control ({refusal.count} so "
                                    f"far): {refusal.reason}", throttle_duration_sec=1.0)
            return
        if self._lockstep and stamp_ns < self._state_ns:
            # control(t_k) must be here before the step [t_k, t_k + h] is integrated
            self.get_logger().error(
                f"quad{self.agent}: lockstep: control stamped {stamp_ns} "
                f"ns arrived after its step (plant at {self._state_ns} ns)",
                throttle_duration_sec=1.0)
        self._control = control
        # in lockstep the stamp is the agent's tick: the plant's own clock may not
        # have taken that tick yet when the control arrives
        self.failsafe.on_control(stamp_ns * 1e-9 if self._lockstep else self._now())

    def _tick(self) -> None:
        now = self._now()
        elapsed = now - self._last_tick
        self._last_tick = now
        if elapsed <= 0.0:
            return  # sim clock paused or jumped back
        self._advance(now, elapsed)
        self._publish(self.get_clock().now().nanoseconds)

    def _on_step(self, msg: Clock) -> None:
        """Lockstep: integrate [t_k, t_k + h], publish odometry(t_k + h), acknowledge."""
        stamp = step_end(msg)
        end = nanoseconds(stamp)
        if end > self._state_ns:  # a repeated step (the clock resends) is only acknowledged
            self._advance(self._state_ns * 1e-9, (end - self._state_ns) * 1e-9)
            self._state_ns = end
            self._publish(end)
        self._participant.ack(stamp)

    def _publish(self, stamp_ns: int) -> None:
        """Odometry (and /tf) of the measured state, stamped ``stamp_ns`` [ns]."""
        self._outputs.publish(self.disturbances.measured(self.sim.state), stamp_ns)

    def _advance(self, now: float, elapsed: float) -> None:
        """Integrate ``elapsed`` [s] from ``now`` [s] with the agent's or the failsafe control."""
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
