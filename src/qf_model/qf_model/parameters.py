"""Physical parameters and actuator limits of one quadcopter of the paper.

Pure numerics: no rclpy here.
"""

from __future__ import annotations

from dataclasses import dataclass

from qf_core.checks import finite_number, positive_number


class PlantParameterError(ValueError):
    """A plant parameter or configuration value is invalid."""


@dataclass(frozen=True)
class QuadcopterParameters:
    """Physical parameters and actuator limits of one quadcopter.

    :param mass: Mass m [kg], peripherals included (paper: 2 kg in formation 1, 3 kg in formation
        2).
    :param gravity: Gravitational acceleration g [m/s²].
    :param max_thrust: Upper limit of the total rotor thrust u [N]; the lower limit is 0 N (rotors
        cannot push down).  ``None`` means ``2.5 m g``.
    :param max_angular_acceleration: Limit ``|τ|`` on each of τ_ψ, τ_θ, τ_φ [rad/s²].
    :param ground_height: Height of the ground plane [m; world, z up]; the vehicle cannot go below
        it.
    :raises PlantParameterError: If a value is not finite, or mass, gravity, max_thrust or
        max_angular_acceleration is not strictly positive.
    """

    mass: float
    gravity: float = 9.81
    max_thrust: float | None = None
    max_angular_acceleration: float = 20.0
    ground_height: float = 0.0

    def __post_init__(self) -> None:
        for name in ('mass', 'gravity', 'max_angular_acceleration'):
            positive_number(getattr(self, name), name, PlantParameterError)
        finite_number(self.ground_height, 'ground_height', PlantParameterError)
        if self.max_thrust is None:
            object.__setattr__(self, 'max_thrust', 2.5 * self.mass * self.gravity)
        positive_number(self.max_thrust, 'max_thrust', PlantParameterError)

    @property
    def hover_thrust(self) -> float:
        """Thrust m g that balances gravity [N]."""
        return self.mass * self.gravity

    @property
    def thrust_limit(self) -> float:
        """``max_thrust`` as a float [N] (never None after construction)."""
        assert self.max_thrust is not None
        return float(self.max_thrust)
