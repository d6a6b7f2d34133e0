"""Trajectory of a formation's virtual leader (VL) as a function of mission time.

The mission planner of a ground station drives the VL through the legs of its
formation's plan (paper, Section 4.2); each agent's commanded slot is the VL
position plus the agent's offset.  With ``tau = t - leg.start_time`` and
``T = leg.duration``, the VL position ``p(t)`` [m; world frame, ENU, z up] is

* join, hover:  ``p = start``                       (hold the point)
* track:        ``p = start + (end - start) * s(tau)``, with ``s(tau) = tau / T``
  for a leg without blend (straight line at constant
  ``speed = |end - start| / T``), and the blended law below otherwise
* sweep:        ``p = start + (end - start) * tau / T + A sin(2 pi tau / P) n``
  with ``n = (-d_y, d_x, 0) / |(d_x, d_y)|``, ``d = end - start``: the unit
  vector across the leg direction in the X-Y plane, to the left of it.

and after the last leg ``p = end`` of the last leg, phase ``done``.

Velocity and acceleration are the exact first and second derivatives of ``p``
within the leg (the agents feed them forward).

**The paper's law (``feedforward: false``).**  Track legs have no blend
(``Leg.blend == 0``): the VL moves at constant speed from the first instant, so
its velocity steps at leg boundaries while its position is continuous.  The
servomechanism formation (paper, Fig. 7) must see the command directly; the
model-following formation smooths it with its own reference model (Fig. 6).
These formations fly exactly this law, bit for bit as before the blend existed
(``missions/paper_scenario.yaml``).

**Blended track legs (``feedforward: true``).**  A formation with command
feed-forward is commanded the VL's velocity and acceleration, and no vehicle
can follow a velocity step; so its track legs (``Leg.blend = T_b > 0``, from the
formation's ``leader_blend``, at most ``T / 2``) ramp the speed up from rest over
``T_b`` at the start and down to rest over ``T_b`` at the end, with constant
speed between, keeping the leg's start, end and duration.  With
``r = 1 / (T - T_b)`` and the quintic smoothstep
``sigma(u) = 10 u^3 - 15 u^4 + 6 u^5`` (``sigma(0) = 0``, ``sigma(1) = 1``,
``sigma'`` and ``sigma''`` zero at both ends) and its integral
``g(u) = 5/2 u^4 - 3 u^5 + u^6`` (``g(1) = 1/2``)::

    s(tau) = r T_b g(tau / T_b)                 0 <= tau < T_b
           = r (tau - T_b / 2)                  T_b <= tau <= T - T_b
           = 1 - r T_b g((T - tau) / T_b)       T - T_b < tau <= T

so ``s(0) = 0``, ``s(T) = 1``, ``s' = r sigma`` and ``s'' = +-(r / T_b) sigma'``:
velocity, acceleration and jerk are zero at both ends of the leg, and
continuous inside it.  The peak speed, ``|end - start| / (T - T_b)``, is higher
than the mean speed ``|end - start| / T`` (``Leg.peak_speed``; the mission's
``max_speed`` bounds the peak), and the peak acceleration is
``1.875 |end - start| / ((T - T_b) T_b)``.  The VL comes to rest at every track
leg boundary, also between two consecutive track legs in the same direction.
Sweeps keep their law (no blend) in both cases.

Sweeps are validated to end after a whole number of half periods, so the sweep
term is zero at both ends and position stays continuous.

Legs cover half-open intervals ``[start_time, end_time)``: at a boundary the
sample belongs to the leg that starts there.

This module does not import rclpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from qf_core.vocabulary import HOLD_PHASES, Phase
from qf_mission.model import FormationPlan, Leg

_CHAIN_TOLERANCE = 1e-9
"""How far a leg may start from the previous leg's end [s and m]."""


@dataclass(frozen=True, eq=False)
class VirtualLeaderSample:
    """The VL at one mission time.

    :ivar time: mission time of the sample [s].
    :ivar position: VL position, shape (3,), read-only [m; world frame].
    :ivar velocity: VL velocity, shape (3,), read-only [m/s; world frame]; the
        derivative of ``position`` within the current leg (zero when done).
    :ivar acceleration: VL acceleration, shape (3,), read-only [m/s²; world frame];
        the second derivative of ``position`` within the current leg (zero when done).
    :ivar yaw: commanded VL yaw [rad; about world z].
    :ivar phase: phase of the current leg, or ``done`` after the last leg.
    :ivar leg_index: index of the current leg in ``plan.legs``; ``len(plan.legs)``
        once done (deliberately not -1, which would silently index the last leg).
    """

    time: float
    position: np.ndarray
    velocity: np.ndarray
    yaw: float
    phase: Phase
    leg_index: int
    acceleration: np.ndarray = field(default_factory=lambda: np.zeros(3))


class VirtualLeaderTrajectory:
    """The VL trajectory of one formation's plan.

    :param plan: a validated formation (from :func:`~.mission_file.parse_mission`); an
        interactive one without legs holds its ground point, ``done`` (its station flies
        its goals as plans of their own, :mod:`~.goals`).
    :raises ValueError: the legs do not chain (a leg starting elsewhere or at
        another time than where and when the previous one ended), which can only
        happen with hand-built :class:`~.model.Leg` objects.
    """

    def __init__(self, plan: FormationPlan) -> None:
        if not plan.legs and not plan.interactive:
            raise ValueError(f'formation {plan.id}: expected at least one leg, found none')
        position = np.asarray(plan.start, dtype=float)
        time = 0.0
        for index, leg in enumerate(plan.legs):
            if (abs(leg.start_time - time) > _CHAIN_TOLERANCE
                    or np.max(np.abs(np.asarray(leg.start) - position)) > _CHAIN_TOLERANCE):
                raise ValueError(
                    f'formation {plan.id}: legs[{index}] expected to start at t = {time:g} s '
                    f'at {position.tolist()}, found t = {leg.start_time:g} s at {list(leg.start)}')
            if not leg.duration > 0.0:
                raise ValueError(f'formation {plan.id}: legs[{index}].duration expected > 0 s, '
                                 f'found {leg.duration!r}')
            if leg.blend != 0.0 and not (leg.phase == Phase.TRACK
                                         and 0.0 < leg.blend <= 0.5 * leg.duration):
                raise ValueError(f'formation {plan.id}: legs[{index}].blend expected 0, or in '
                                 f'(0, duration / 2] for a track leg, found {leg.blend!r} '
                                 f'in a {leg.phase} leg of {leg.duration:g} s')
            position = np.asarray(leg.end, dtype=float)
            time = leg.end_time
        self._plan = plan
        self._legs = plan.legs
        self._starts = np.array([leg.start_time for leg in plan.legs])
        self._duration = time

    @property
    def plan(self) -> FormationPlan:
        """The formation plan being flown."""
        return self._plan

    @property
    def duration(self) -> float:
        """Mission time at which the last leg ends and the VL is ``done`` [s]."""
        return self._duration

    @property
    def end_position(self) -> np.ndarray:
        """Position held once done, shape (3,) [m; world frame]."""
        return np.asarray(self._plan.end, dtype=float)

    def leg_index(self, t: float) -> int:
        """Index of the leg flown at mission time ``t``; ``len(plan.legs)`` once done."""
        _check_time(t)
        if t >= self._duration:
            return len(self._legs)
        return int(np.searchsorted(self._starts, t, side='right')) - 1

    def sample(self, t: float) -> VirtualLeaderSample:
        """The VL at mission time ``t`` [s].

        :param t: mission time [s], finite and >= 0.
        :raises ValueError: ``t`` is negative, NaN or infinite.
        """
        index = self.leg_index(t)
        if index == len(self._legs):
            position = self.end_position
            velocity, acceleration = np.zeros(3), np.zeros(3)
            phase = Phase.DONE
        else:
            leg = self._legs[index]
            position, velocity, acceleration = _leg_state(leg, t - leg.start_time)
            phase = leg.phase
        for array in (position, velocity, acceleration):
            array.setflags(write=False)
        return VirtualLeaderSample(float(t), position, velocity, self._plan.yaw, phase, index,
                                   acceleration)

    def sample_many(self, times: Sequence[float] | np.ndarray) -> np.ndarray:
        """VL positions at many mission times, vectorised (for plan-time checks).

        :param times: mission times [s], shape (n,), each finite and >= 0, any order.
        :return: positions, shape (n, 3) [m; world frame]; row k is
            ``sample(times[k]).position``.
        :raises ValueError: a time is negative, NaN or infinite, or ``times`` is not 1-D.
        """
        t = np.asarray(times, dtype=float)
        if t.ndim != 1:
            raise ValueError(f'times: expected a 1-D array of mission times, '
                             f'found shape {t.shape}')
        if t.size and (not np.all(np.isfinite(t)) or np.min(t) < 0.0):
            bad = t[~np.isfinite(t) | (t < 0.0)][0]
            raise ValueError(f'times: expected finite mission times >= 0 s, found {bad!r}')
        out = np.empty((t.size, 3))
        index = np.searchsorted(self._starts, t, side='right') - 1
        done = t >= self._duration
        out[done] = self.end_position
        for k, leg in enumerate(self._legs):
            mask = (index == k) & ~done
            if not np.any(mask):
                continue
            out[mask] = _leg_positions(leg, t[mask] - leg.start_time)
        return out


def _check_time(t: float) -> None:
    if not isinstance(t, (int, float, np.floating, np.integer)) or isinstance(t, bool) \
            or not math.isfinite(t) or t < 0.0:
        raise ValueError(f't: expected a finite mission time >= 0 s, found {t!r}')


def _lateral(leg: Leg) -> np.ndarray:
    """Unit vector across the leg, to the left of its X-Y direction, shape (3,)."""
    dx = leg.end[0] - leg.start[0]
    dy = leg.end[1] - leg.start[1]
    norm = math.hypot(dx, dy)
    return np.array([-dy / norm, dx / norm, 0.0])


def _progress(leg: Leg, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Blended track progress ``s``, ``s'`` [1/s] and ``s''`` [1/s²] at ``tau`` (module
    docstring); ``leg.blend`` must be > 0."""
    duration, blend = leg.duration, leg.blend
    rate = 1.0 / (duration - blend)
    rising = tau < blend
    falling = tau > duration - blend
    u = np.where(rising, tau / blend, np.where(falling, (duration - tau) / blend, 0.0))
    g = u ** 4 * (2.5 - 3.0 * u + u ** 2)            # ∫ sigma, g(1) = 1/2
    sigma = u ** 3 * (10.0 - 15.0 * u + 6.0 * u ** 2)  # smoothstep, sigma(1) = 1
    d_sigma = 30.0 * u ** 2 * (1.0 - u) ** 2
    s = np.where(rising, rate * blend * g,
                 np.where(falling, 1.0 - rate * blend * g, rate * (tau - 0.5 * blend)))
    ds = np.where(rising | falling, rate * sigma, rate)
    dds = np.where(rising, rate / blend * d_sigma,
                   np.where(falling, -rate / blend * d_sigma, 0.0))
    return s, ds, dds


def _leg_positions(leg: Leg, tau: np.ndarray) -> np.ndarray:
    """Positions at times ``tau`` since the leg start, shape (n, 3) [m]."""
    start = np.asarray(leg.start, dtype=float)
    if leg.phase in HOLD_PHASES:
        return np.broadcast_to(start, (tau.size, 3)).copy()
    delta = np.asarray(leg.end, dtype=float) - start
    if leg.blend > 0.0:
        return start + np.outer(_progress(leg, tau)[0], delta)
    positions = start + np.outer(tau / leg.duration, delta)
    if leg.phase == Phase.SWEEP:
        assert leg.period is not None
        positions += np.outer(leg.amplitude * np.sin(2.0 * math.pi * tau / leg.period),
                              _lateral(leg))
    return positions


def _leg_state(leg: Leg, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position [m], velocity [m/s] and acceleration [m/s²] at ``tau`` s into the leg.

    Sweep: ``v = d / T + A ω cos(ω τ) n`` and ``a = −A ω² sin(ω τ) n`` with ω = 2π / P;
    track: ``v = d / T``, ``a = 0`` without blend, ``v = d s'(τ)``, ``a = d s''(τ)``
    with one (module docstring); join, hover: both zero.
    """
    position = _leg_positions(leg, np.array([tau]))[0]
    acceleration = np.zeros(3)
    if leg.phase in HOLD_PHASES:
        return position, np.zeros(3), acceleration
    delta = np.asarray(leg.end, dtype=float) - np.asarray(leg.start, dtype=float)
    if leg.blend > 0.0:
        _, ds, dds = _progress(leg, np.array([tau]))
        return position, delta * float(ds[0]), delta * float(dds[0])
    velocity = delta / leg.duration
    if leg.phase == Phase.SWEEP:
        assert leg.period is not None
        omega = 2.0 * math.pi / leg.period
        velocity = velocity + leg.amplitude * omega * math.cos(omega * tau) * _lateral(leg)
        acceleration = -leg.amplitude * omega ** 2 * math.sin(omega * tau) * _lateral(leg)
    return position, velocity, acceleration
