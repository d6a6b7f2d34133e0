"""Disturbances of the simulated plant: steady wind, Dryden gusts, odometry noise.

Pure numerics: no rclpy here.  Everything is seeded and advanced in fixed steps, so
a lockstep run is the same on every machine and every run.

Wind acts on the vehicle as linear drag on the air-relative velocity::

    F = c_d (w − v),     w = w̄ + w_g(t)     [N; world ENU]

with ``c_d`` [kg/s] (``drag_coefficient``), the steady wind w̄ [m/s; world] and the
gust w_g of the Dryden model of MIL-F-8785C (low altitude, h < 1000 ft), produced by
forming filters driven by white noise (below), with airspeed V = max(‖w̄‖, 1 m/s) and
the filters in the mean-wind axes (u along w̄, v across it, w up)::

    H_u(s) = σ_u √(2 L_u / (π V)) / (1 + (L_u/V) s)
    H_v(s) = σ_v √(L_v / (π V)) (1 + √3 (L_v/V) s) / (1 + (L_v/V) s)²   (w likewise)

    L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2    [h, L in ft]
    σ_w = 0.1 W₂₀,  σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4

W₂₀ is the wind speed at 20 ft (``gust_intensity``: light 7.7 m/s, moderate 15.4 m/s,
severe 23.1 m/s in the standard).  The standard's spectra are one-sided in the
temporal frequency ω (σ² = ∫₀^∞ Φ dω), so the filters are driven by white noise of
two-sided spectral density π: a zero-order-held sample of variance π/Δt per step
Δt, through the filters discretised exactly.  Odometry noise is white
and Gaussian on position [m] and velocity [m/s] (``noise_position``,
``noise_velocity``), added to what the plant publishes, never to its state.
"""

from __future__ import annotations

import math
import operator
from typing import Final

import numpy as np
import scipy.linalg  # type: ignore[import-untyped]

from qf_core.checks import FloatArray
from qf_mission.disturbance import DisturbanceConfig, DisturbanceError
from qf_model import N_STATES, X_DOT, Y_DOT, Z_DOT, X, Y, Z

FEET: Final = 0.3048
"""Metres per foot."""
MIN_AIRSPEED: Final = 1.0
"""Least airspeed V of the forming filters [m/s] (a vehicle hovering in calm air)."""
MIN_ALTITUDE: Final = 3.0
"""Least altitude h of the scale lengths [m] (the standard's formulas fail at the ground)."""

__all__ = ['DisturbanceConfig', 'DisturbanceError', 'Disturbances', 'DrydenGusts',
           'dryden_parameters']


def dryden_parameters(gust_intensity: float, altitude: float) -> tuple[FloatArray, FloatArray]:
    """σ [m/s] and L [m] of the u, v, w gusts at altitude h [m] (MIL-F-8785C, low altitude).

    :return: (σ_u, σ_v, σ_w), (L_u, L_v, L_w).
    """
    h = max(altitude, MIN_ALTITUDE) / FEET
    factor = 0.177 + 0.000823 * h
    sigma_w = 0.1 * gust_intensity
    sigma_uv = sigma_w / factor ** 0.4
    length_uv = h / factor ** 1.2 * FEET
    return (np.array([sigma_uv, sigma_uv, sigma_w]),
            np.array([length_uv, length_uv, h * FEET]))


def _forming_filter(sigma: float, length: float, airspeed: float,
                    longitudinal: bool) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(A, B, C) of one Dryden forming filter (module docstring) driven by white noise."""
    tau = length / airspeed
    if longitudinal:
        gain = sigma * math.sqrt(2.0 * length / (math.pi * airspeed))
        return np.array([[-1.0 / tau]]), np.array([[1.0 / tau]]), np.array([[gain]])
    gain = sigma * math.sqrt(length / (math.pi * airspeed))
    a = np.array([[0.0, 1.0], [-1.0 / tau ** 2, -2.0 / tau]])
    b = np.array([[0.0], [1.0]])
    c = gain / tau ** 2 * np.array([[1.0, math.sqrt(3.0) * tau]])
    return a, b, c


class DrydenGusts:
    """Gust velocity w_g [m/s; world ENU] of the Dryden model, advanced in fixed steps.

    :param gust_intensity: W₂₀ [m/s].
    :param altitude: h [m] of the scale lengths.
    :param mean_wind: w̄ [m/s; world], which sets V and the u axis.
    :param step: Δt [s] of :meth:`advance`.
    :param rng: the random stream (seeded by the caller).
    """

    def __init__(self, gust_intensity: float, altitude: float, mean_wind: FloatArray,
                 step: float, rng: np.random.Generator) -> None:
        sigma, length = dryden_parameters(gust_intensity, altitude)
        self.sigma, self.length = sigma, length
        speed = float(np.linalg.norm(mean_wind[:2]))
        self.airspeed = max(float(np.linalg.norm(mean_wind)), MIN_AIRSPEED)
        u_axis = (np.array([mean_wind[0], mean_wind[1], 0.0]) / speed if speed > 0.0
                  else np.array([1.0, 0.0, 0.0]))
        axes = np.column_stack([u_axis, [-u_axis[1], u_axis[0], 0.0], [0.0, 0.0, 1.0]])
        self._axes: list[list[float]] = axes.tolist()  # mean-wind axes -> world, by rows
        # per filter (Φ rows, Γ √(π/Δt), C) in plain floats: a few entries each
        self._filters: list[tuple[list[list[float]], list[float], list[float]]] = []
        for k in range(3):
            a, b, c = _forming_filter(float(sigma[k]), float(length[k]), self.airspeed, k == 0)
            n = a.shape[0]
            block = np.zeros((n + 1, n + 1))
            block[:n, :n], block[:n, n:] = a, b
            exponential = scipy.linalg.expm(block * step)
            phi, gamma = exponential[:n, :n], exponential[:n, n:]
            self._filters.append((phi.tolist(), (gamma[:, 0] * math.sqrt(math.pi / step)).tolist(),
                                  c[0].tolist()))
        self._states = [[0.0] * len(gamma) for _, gamma, _ in self._filters]
        self._rng = rng
        self._gust = np.zeros(3)

    @property
    def gust(self) -> FloatArray:
        """w_g now [m/s; world ENU]."""
        return self._gust.copy()

    def advance(self) -> FloatArray:
        """Advance one step Δt and return w_g [m/s; world ENU].

        Per filter ``s ← Φ s + Γ n`` with its white-noise sample n and output ``C s``
        along its axis (u, v, w), then ``w_g = [e_u, e_v, e_w] [C_u s_u, C_v s_v, C_w s_w]``
        with the mean-wind axes e in the world frame; in plain floats (a few entries).
        """
        noise = self._rng.standard_normal(3).tolist()
        along = []
        for k, (phi, gamma, c) in enumerate(self._filters):
            state = self._states[k]
            state = [_dot(row, state) + g * noise[k] for row, g in zip(phi, gamma)]
            self._states[k] = state
            along.append(_dot(c, state))
        self._gust = np.array([_dot(row, along) for row in self._axes])
        return self._gust.copy()


def _dot(a: list[float], b: list[float]) -> float:
    """Σ a_i b_i of two short lists of floats."""
    return sum(map(operator.mul, a, b))


class Disturbances:
    """The wind and the odometry noise of one plant.

    :param config: the options.
    :param step: Δt [s] at which :meth:`wind` is advanced (the plant's tick).
    :param stream: told apart from other plants of the same seed (the quadcopter number),
        so every plant has its own gusts and noise.
    """

    def __init__(self, config: DisturbanceConfig, step: float, stream: int = 0) -> None:
        self.config = config
        self._wind = np.array(config.wind, dtype=float)
        streams = np.random.SeedSequence([config.seed, stream]).spawn(2)
        self._gusts = (DrydenGusts(config.gust_intensity, config.turbulence_altitude,
                                   self._wind, step, np.random.default_rng(streams[0]))
                       if config.gust_intensity > 0.0 else None)
        self._noise = np.random.default_rng(streams[1])

    @property
    def drag_coefficient(self) -> float:
        """c_d [kg/s], 0 when no wind acts (the paper's plant)."""
        return self.config.drag_coefficient if self.config.windy else 0.0

    def wind(self) -> FloatArray:
        """Advance the gusts one step; the wind w = w̄ + w_g over it [m/s; world ENU]."""
        if self._gusts is None:
            return self._wind.copy()
        return self._wind + self._gusts.advance()

    def measured(self, state: FloatArray) -> FloatArray:
        """x_q as the odometry reports it: position and velocity with noise added."""
        if not self.config.noisy:
            return state
        if state.shape != (N_STATES,):
            raise DisturbanceError(f'state: expected ({N_STATES},) but found {state.shape}')
        out = state.copy()
        noise = self._noise.standard_normal(6).tolist()
        position, velocity = self.config.noise_position, self.config.noise_velocity
        for index, sample in zip((X, Y, Z), noise[:3]):
            out[index] += position * sample
        for index, sample in zip((X_DOT, Y_DOT, Z_DOT), noise[3:]):
            out[index] += velocity * sample
        return out
