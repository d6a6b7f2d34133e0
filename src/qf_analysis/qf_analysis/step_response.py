"""Step response of the agents per leg: rise time, overshoot and settling time.

The numbers are python-control's (``control.step_info``), the same the unit tests
of the controllers use, on the response normalised to the command change,

    r(t) = (y(t) - y_initial) / (y_final - y_initial),

so that r goes from 0 to 1 whatever the step's size and sign:

* rise time: from the first sample with r >= 0.1 to the first with r >= 0.9 [s];
* overshoot: (max r - 1) * 100 [% of the change], 0 when r never passes 1;
* settling time: time after the step of the first sample from which
  |r - 1| < 0.02 for good [s]; NaN when the response has not settled by the end.

The recorded odometry is sampled (about 100 Hz), so before ``step_info`` each
sample interval is cut into :data:`SUBSAMPLES` by linear interpolation: the
crossing times are then those of the piecewise-linear response, to a tenth of a
sample period, instead of falling on the next sample.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import control  # type: ignore[import-untyped]
import numpy as np

from qf_core.checks import is_finite_number
from qf_core.vocabulary import Phase

from .data import AXES, FloatArray
from .legs import MIN_STEP, LegSpec
from .sampling import value_before

RISE_LOW = 0.10
"""Start of the rise, as a fraction of the command change."""
RISE_HIGH = 0.90
"""End of the rise, as a fraction of the command change."""
SETTLING_BAND = 0.02
"""Settling band around the final value, as a fraction of the command change."""
SUBSAMPLES = 10
"""Linear subdivisions of each sample interval before ``control.step_info`` (1: none)."""


@dataclass(frozen=True)
class StepMetrics:
    """Step-response numbers of one axis, relative to a command change y0 -> y_final.

    :ivar rise_time: time from 10 % to 90 % of the change [s]; NaN when 90 % is never reached.
    :ivar overshoot: largest excursion past y_final [% of the change]; 0 when none.
    :ivar settling_time: time after the step from which the response stays within
        2 % of the change around y_final [s]; NaN when it has not settled by the end of
        the window.
    :ivar final_error: response minus y_final at the end of the window [m].
    """

    rise_time: float
    overshoot: float
    settling_time: float
    final_error: float


def _subdivide(t: FloatArray, r: FloatArray, parts: int) -> tuple[FloatArray, FloatArray]:
    """Samples (t, r) with each interval cut into ``parts`` by linear interpolation."""
    if parts <= 1 or len(t) < 2:
        return t, r
    fraction = np.arange(parts) / parts
    fine = (t[:-1, None] + fraction[None, :] * np.diff(t)[:, None]).ravel()
    fine = np.append(fine, t[-1])
    return fine, np.interp(fine, t, r)


def step_metrics(t: FloatArray, y: FloatArray, t_step: float, y_initial: float, y_final: float,
                 t_end: float = math.inf, *, band: float = SETTLING_BAND,
                 subsamples: int = SUBSAMPLES) -> StepMetrics:
    """Rise time (10-90 %), overshoot [%] and settling time (``band``) of a response.

    The samples with ``t_step <= t <= t_end`` are normalised as in the module
    docstring and measured by ``control.step_info`` with the final value 1.

    :param t: sample times [s], increasing, shape (N,).
    :param y: response (e.g. position on one axis) [m], shape (N,).
    :param t_step: time of the command change [s].
    :param y_initial: value before the change [m].
    :param y_final: commanded value after the change [m]; must differ from ``y_initial``.
    :param t_end: end of the window [s] (the next command change on that axis).
    :param band: settling band as a fraction of the change.
    :param subsamples: linear subdivisions of each sample interval (1: the samples as they are).
    :raises ValueError: when the change is zero or the shapes differ.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError(f"expected t and y of the same shape (N,), found {t.shape} and {y.shape}")
    change = y_final - y_initial
    if change == 0 or not is_finite_number(change):
        raise ValueError(f"expected a finite non-zero command change, found {y_initial} -> "
                         f"{y_final}")
    window = (t >= t_step) & (t <= t_end) & np.isfinite(y)
    tw, yw = t[window], y[window]
    if len(tw) == 0:
        return StepMetrics(math.nan, math.nan, math.nan, math.nan)
    r = (yw - y_initial) / change
    final_error = float(yw[-1] - y_final)
    if not np.any(r >= RISE_HIGH):  # never reached: step_info has no rise to measure
        return StepMetrics(math.nan, 0.0, math.nan, final_error)
    fine_t, fine_r = _subdivide(tw - t_step, r, subsamples)
    info = control.step_info(fine_r, timepts=fine_t, final_output=1.0,
                             SettlingTimeThreshold=band, RiseTimeLimits=(RISE_LOW, RISE_HIGH))
    return StepMetrics(float(info["RiseTime"]), float(info["Overshoot"]),
                       float(info["SettlingTime"]), final_error)


@dataclass(frozen=True)
class LegStep:
    """Step metrics of one agent on one axis for the command change of one leg.

    :ivar t_step: mission time of the leg boundary [s].
    :ivar t_end: end of the window: the next leg that moves the axis, or the end of data [s].
    :ivar y_initial: command before the boundary (for join: the measured start position) [m].
    :ivar y_final: command after the leg, held until ``t_end`` [m].
    """

    agent: int
    formation: int
    scheme: str
    leg: int
    phase: str
    axis: str
    t_step: float
    t_end: float
    y_initial: float
    y_final: float
    metrics: StepMetrics


def leg_steps(legs: Sequence[LegSpec], t_response: FloatArray, response: FloatArray,
              t_command: FloatArray, command: FloatArray, *, agent: int = 0, formation: int = 0,
              scheme: str = "", min_step: float = MIN_STEP) -> list[LegStep]:
    """Step metrics of every leg boundary and axis where the command changes by >= ``min_step``.

    The command is taken as left-continuous: the value before a boundary is the last
    command sample before it; the final value is the last sample before the next leg
    that moves the axis (the window's end), since the axis holds in between. For the
    join the initial value is the measured position at the boundary (the agents
    start wherever they are). Sweep legs get none (the command is not
    a step); for track legs the command is a ramp, so the rise time includes the
    ramp's own duration: the numbers compare the schemes on the same command.

    :param legs: the legs, in mission time, sorted.
    :param t_response: times of the response samples (mission time) [s], (N,).
    :param response: measured position [m; world], (N, 3).
    :param t_command: times of the command samples (mission time) [s], (K,).
    :param command: commanded slot [m; world], (K, 3).
    :param min_step: smallest command change that is measured [m].
    """
    out: list[LegStep] = []
    if len(t_response) == 0 or len(t_command) == 0:
        return out
    data_end = float(t_response[-1])
    for k, leg in enumerate(legs):
        if leg.phase == Phase.SWEEP or leg.start > data_end:
            continue
        join = leg.phase == Phase.JOIN
        before = (np.array([np.interp(leg.start, t_response, response[:, a]) for a in range(3)])
                  if join else value_before(t_command, command, leg.start))
        for a, axis in enumerate(AXES):
            if not join and not leg.moves[a]:
                continue
            t_end = next((later.start for later in legs[k + 1:] if later.moves[a]), math.inf)
            # the axis holds from the leg's end to t_end: the last command before t_end is
            # the final value, robust to a command that reaches the agent late
            final = (value_before(t_command, command, max(t_end, leg.end))
                     if math.isfinite(t_end) else command[-1])
            if not abs(final[a] - before[a]) >= min_step:
                continue
            m = step_metrics(t_response, response[:, a], leg.start, float(before[a]),
                             float(final[a]), t_end)
            out.append(LegStep(agent, formation, scheme, leg.index, leg.phase, axis, leg.start,
                               min(t_end, data_end), float(before[a]), float(final[a]), m))
    return out
