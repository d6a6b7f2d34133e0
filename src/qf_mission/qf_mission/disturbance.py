"""Disturbance options of the simulated plants: wind, Dryden gusts, odometry noise.

One options object for the mission file (``disturbance``, docs/mission-format.md),
the plant parameters and the plant's disturbance model
(:mod:`qf_plant_sim.disturbance`, which has the equations).  Pure: no rclpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from qf_core.checks import finite_vector

__all__ = ['DisturbanceConfig', 'DisturbanceError']


class DisturbanceError(ValueError):
    """A disturbance option is out of range; the message names it."""


@dataclass(frozen=True)
class DisturbanceConfig:
    """The disturbance options of one plant (docs/mission-format.md, ``disturbance``).

    :ivar wind: steady wind w̄ [m/s; world ENU], shape (3,).
    :ivar gust_intensity: W₂₀ [m/s] >= 0; 0: no gusts.
    :ivar turbulence_altitude: h of the scale lengths [m] > 0.
    :ivar drag_coefficient: c_d [kg/s] > 0 (with wind or gusts).
    :ivar noise_position: odometry position noise, standard deviation [m] >= 0.
    :ivar noise_velocity: odometry velocity noise, standard deviation [m/s] >= 0.
    :ivar seed: seed of the plants' random streams (gusts, noise); each plant adds its
        quadcopter number.
    """

    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_intensity: float = 0.0
    turbulence_altitude: float = 10.0
    drag_coefficient: float = 0.5
    noise_position: float = 0.0
    noise_velocity: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        wind = finite_vector(self.wind, 3, 'wind', DisturbanceError)
        object.__setattr__(self, 'wind', (float(wind[0]), float(wind[1]), float(wind[2])))
        for name in ('gust_intensity', 'noise_position', 'noise_velocity'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise DisturbanceError(f'{name}: expected a finite number >= 0, found {value!r}')
        for name in ('turbulence_altitude', 'drag_coefficient'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise DisturbanceError(f'{name}: expected a finite number > 0, found {value!r}')

    def parameters(self) -> dict[str, object]:
        """The plant node parameters of these options (docs/interfaces.md)."""
        return {'wind': list(self.wind), 'gust_intensity': self.gust_intensity,
                'turbulence_altitude': self.turbulence_altitude,
                'drag_coefficient': self.drag_coefficient,
                'noise_position': self.noise_position, 'noise_velocity': self.noise_velocity,
                'disturbance_seed': self.seed}

    @property
    def windy(self) -> bool:
        """Whether any wind acts (steady or gusts)."""
        return self.gust_intensity > 0.0 or any(v != 0.0 for v in self.wind)

    def describe(self) -> str:
        """One line for the log: what disturbs the plant."""
        if not (self.windy or self.noisy):
            return 'no disturbance'
        return (f'wind {list(self.wind)} m/s, gusts W20 {self.gust_intensity:g} m/s at '
                f'{self.turbulence_altitude:g} m, drag {self.drag_coefficient:g} kg/s, '
                f'odometry noise '
                f'{self.noise_position:g} m / {self.noise_velocity:g} m/s, seed {self.seed}')

    @property
    def noisy(self) -> bool:
        """Whether the odometry is noisy."""
        return self.noise_position > 0.0 or self.noise_velocity > 0.0
