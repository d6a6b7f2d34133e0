"""The plant node's parameters: one table (see :mod:`qf_ros.parameters`).

Names, defaults and ranges are the user interface of ``/formation{F}/quad{i}/plant``
(docs/interfaces.md); the disturbance options come from the mission's
``disturbance`` (docs/mission-format.md, :mod:`.disturbance`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qf_core.checks import FloatArray, all_finite
from qf_core.subscriptions import PlantSubscriptions
from qf_mission.disturbance import DisturbanceConfig
from qf_model import hover_state
from qf_ros.parameters import setting

from .simulator import DEFAULT_INTEGRATION_STEP


@dataclass(frozen=True)
class PlantSettings:
    """Parameters of one plant (see :mod:`qf_ros.parameters`)."""

    formation: int = setting(1, "formation number", range=(1, 1000))
    agent: int = setting(1, "quadcopter number (global)", range=(1, 100000))
    mass: float = setting(2.0, "mass [kg] (paper: 2 kg formation 1, 3 kg formation 2)",
                          range=(0.05, 100.0))
    initial_position: tuple[float, ...] = setting(
        (0.0, 0.0, 0.0), "initial position [m; world ENU]")
    initial_yaw: float = setting(0.0, "initial yaw [rad]", range=(-3.2, 3.2))
    model: str = setting(
        "nonlinear", "plant model: nonlinear (eq. 2) or linear (hover linearisation)")
    integration_step: float = setting(DEFAULT_INTEGRATION_STEP, "fixed RK4 step [s]",
                                      range=(1e-4, 0.01))
    publish_rate: float = setting(
        100.0, "odometry rate, also the integration tick [Hz]", range=(1.0, 1000.0))
    tf_rate: float = setting(
        20.0, "/tf broadcast rate [Hz]: every round(publish_rate / tf_rate)-th odometry "
        "(cost: docs/performance.md); 0: no /tf", range=(0.0, 1000.0))
    control_timeout: float = setting(
        0.5, "no valid control for this long engages the failsafe [s]", range=(0.01, 10.0),
        read_only=False)
    failsafe_hold_time: float = setting(
        10.0, "the failsafe holds the height this long, then lands [s]", range=(0.0, 3600.0),
        read_only=False)
    failsafe_descent_rate: float = setting(
        0.5, "failsafe descent speed [m/s]", range=(0.05, 5.0), read_only=False)
    geofence_shape: str = setting(
        "none", "geofence shape: none, box or cylinder; leaving it engages the failsafe")
    geofence_bounds: tuple[float, ...] = setting(
        (0.0,), "geofence bounds [m; world]: box [x_min, x_max, y_min, y_max], "
        "cylinder [x_centre, y_centre, radius]")
    geofence_ceiling: float = setting(
        1000.0, "geofence ceiling [m; world z]; the ground is the floor", range=(0.1, 1e5))
    lockstep: bool = setting(
        False, "lockstep sim time: integrate one step per /lockstep/step and acknowledge it")
    wind: tuple[float, ...] = setting(
        (0.0, 0.0, 0.0), "steady wind [m/s; world ENU] (drag on the air-relative velocity)")
    gust_intensity: float = setting(
        0.0, "Dryden gusts (MIL-F-8785C): wind speed at 20 ft W20 [m/s]; 0: no gusts",
        range=(0.0, 50.0))
    turbulence_altitude: float = setting(
        10.0, "altitude of the Dryden scale lengths [m]", range=(0.1, 300.0))
    drag_coefficient: float = setting(
        0.5, "linear drag c_d of the wind force F = c_d (w - v) [kg/s]", range=(0.001, 100.0))
    noise_position: float = setting(
        0.0, "odometry position noise, standard deviation [m]", range=(0.0, 10.0))
    noise_velocity: float = setting(
        0.0, "odometry velocity noise, standard deviation [m/s]", range=(0.0, 10.0))
    disturbance_seed: int = setting(
        0, "seed of the gusts and the noise (with the quadcopter number)",
        range=(0, 2**31 - 1))

    def subscriptions(self) -> PlantSubscriptions:
        """What this plant subscribes to (:mod:`qf_core.subscriptions`): its agent's control."""
        return PlantSubscriptions.of(self.formation, self.agent)

    def initial_state(self) -> FloatArray:
        """x_q at rest on ``initial_position`` [m; world ENU] with ``initial_yaw`` [rad].

        :raises ValueError: when ``initial_position`` is not three finite numbers.
        """
        position = list(self.initial_position)
        if len(position) != 3 or not all_finite(np.array(position, dtype=float)):
            raise ValueError(f"plant quad{self.agent}: initial_position: expected 3 finite "
                             f"numbers [m], found {position}")
        return hover_state(position, self.initial_yaw)

    def summary(self) -> str:
        """One line of what the plant flies: model, mass [kg], start [m; world ENU],
        odometry rate [Hz], RK4 step [s] and disturbances."""
        return (f"quad{self.agent}: {self.model} model, m = {self.mass} kg, at "
                f"{list(self.initial_position)} m, {self.publish_rate:g} Hz odometry, RK4 step "
                f"{self.integration_step:g} s; {self.disturbance().describe()}")

    def tf_every(self) -> int:
        """Odometry messages per ``/tf`` broadcast (the nearest decimation of
        ``publish_rate`` to ``tf_rate``, at least 1); 0 when ``tf_rate`` is 0."""
        if self.tf_rate <= 0.0:
            return 0
        return max(1, round(self.publish_rate / self.tf_rate))

    def disturbance(self) -> DisturbanceConfig:
        """The disturbance options of these parameters.

        :raises ValueError: when ``wind`` is not three finite numbers.
        """
        return DisturbanceConfig(
            wind=tuple(self.wind), gust_intensity=self.gust_intensity,  # type: ignore[arg-type]
            turbulence_altitude=self.turbulence_altitude, drag_coefficient=self.drag_coefficient,
            noise_position=self.noise_position, noise_velocity=self.noise_velocity,
            seed=self.disturbance_seed)
