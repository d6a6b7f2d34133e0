"""When a plant flies its agent's control and when its own failsafe (pure, no rclpy).

The plant applies the agent's latest valid control while it is fresher than
``control_timeout``. Without one (the agent died, its link is down, NaN) the
failsafe holds the height it had at that moment and brakes horizontally
(:func:`~qf_plant_sim.simulator.failsafe_control` with ``hold_altitude``); after
``hold_time`` without control it descends at ``descent_rate`` and cuts the
motors on the ground. Valid control hands the plant back to the agent at once
(a respawned agent takes over where the failsafe held it). Out of the geofence
the failsafe lands at once, for the rest of the run. Times are seconds on the
plant's clock (sim time in lockstep).
"""

from __future__ import annotations

from dataclasses import dataclass

from qf_core.checks import FloatArray
from qf_core.vocabulary import PlantControl
from qf_mission.geofence import Geofence
from qf_model import QuadcopterParameters, X, Y, Z

from .simulator import failsafe_control


@dataclass(frozen=True)
class Switch:
    """A change of whose control the plant applies.

    :param to: the new :class:`~qf_core.vocabulary.PlantControl`.
    :param line: what to log (a warning into the failsafe, a note out of it).
    """

    to: str
    line: str


class PlantFailsafe:
    """Chooses between the agent's control and the failsafe's, and computes the latter.

    :param agent: quadcopter number (for log lines).
    :param params: the quadcopter's parameters.
    :param control_timeout: no valid control for this long engages the failsafe [s].
    :param hold_time: the failsafe holds the height this long, then lands [s].
    :param descent_rate: failsafe descent speed [m/s].
    """

    def __init__(self, agent: int, params: QuadcopterParameters, control_timeout: float,
                 hold_time: float, descent_rate: float) -> None:
        self.agent, self.params = agent, params
        self.control_timeout, self.hold_time = control_timeout, hold_time
        self.descent_rate = descent_rate
        self.mode: str = PlantControl.HOLD  # until the first control: on the ground, motors off
        self._control_time: float | None = None
        self._hold_since = 0.0
        self._hold_altitude: float | None = None  # None: hold where the first update finds it
        self.fence_breached = False

    def on_control(self, at: float) -> None:
        """Valid control arrived, stamped or received at ``at`` [s]."""
        self._control_time = at

    def breach(self) -> None:
        """The state left the geofence: land now, never hand back."""
        self.fence_breached = True

    def check_fence(self, fence: Geofence | None, state: FloatArray) -> str | None:
        """Whether the state x_q has just left ``fence`` (None: no fence): then
        :meth:`breach`, and the line to log (an error); else None."""
        if fence is None or self.fence_breached or fence.contains(state[[X, Y, Z]]):
            return None
        self.breach()
        return (f"quad{self.agent}: left the geofence ({fence.describe()}) at "
                f"{[round(float(v), 2) for v in state[[X, Y, Z]]]} m: failsafe (brake, "
                "descend, motors off on the ground) for the rest of the run")

    def update(self, now: float, state: FloatArray) -> Switch | None:
        """Whose control applies at ``now`` [s] with the state x_q; the switch made, if any."""
        if self._hold_altitude is None:  # the first update: hold from here, from now
            self._hold_since, self._hold_altitude = now, float(state[Z])
        stale = self._control_time is None or now - self._control_time > self.control_timeout
        if self.fence_breached:
            wanted: str = PlantControl.LAND
        elif not stale:
            wanted = PlantControl.AGENT
        elif self.mode == PlantControl.AGENT:
            wanted = PlantControl.HOLD
        elif self.mode == PlantControl.HOLD and now - self._hold_since >= self.hold_time:
            wanted = PlantControl.LAND
        else:
            wanted = self.mode
        if wanted == self.mode:
            return None
        self.mode = wanted
        q = f"quad{self.agent}"
        if wanted == PlantControl.AGENT:
            return Switch(wanted, f"{q}: control received, agent in command")
        if wanted == PlantControl.HOLD:
            self._hold_since, self._hold_altitude = now, float(state[Z])
            return Switch(wanted, f"{q}: no valid control for {self.control_timeout:g} s: "
                                  f"failsafe: hold {self._hold_altitude:.2f} m and brake, "
                                  f"land after {self.hold_time:g} s")
        why = ("left the geofence" if self.fence_breached
               else f"no valid control for {self.hold_time:g} s of hold")
        return Switch(wanted, f"{q}: failsafe: landing ({why}); motors off on the ground")

    def control(self, state: FloatArray) -> FloatArray:
        """The failsafe's Υ for the state x_q (:func:`failsafe_control`)."""
        hold = self._hold_altitude if self.mode == PlantControl.HOLD else None
        return failsafe_control(state, self.params, self.descent_rate, hold_altitude=hold)
