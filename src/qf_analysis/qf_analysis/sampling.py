"""Time grids and resampling shared by the metrics.

Series are (t [s], values) with ``t`` increasing; every function keeps the time
base it is given (bag time or mission time).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from .data import FloatArray, empty

ALIGN_DT = 0.05
"""Step of the common time grid for time-aligned positions and altitudes [s]."""


def time_grid(series: Iterable[FloatArray], dt: float = ALIGN_DT) -> FloatArray:
    """A grid of step ``dt`` [s] from the earliest to the latest sample of any series."""
    ts = [np.asarray(t, dtype=float) for t in series if len(t)]
    if not ts:
        return empty()
    start = min(float(t[0]) for t in ts)
    end = max(float(t[-1]) for t in ts)
    grid: FloatArray = start + dt * np.arange(int(math.floor((end - start) / dt)) + 1,
                                              dtype=float)
    return grid


def resample(grid: FloatArray, t: FloatArray, values: FloatArray) -> FloatArray:
    """Linear interpolation of ``values`` (N, k) at ``grid``; NaN outside [t0, tN].

    :return: (len(grid), k) [unit of ``values``].
    """
    values = np.asarray(values, dtype=float)
    width = values.shape[1] if values.ndim == 2 else 1
    out = np.full((len(grid), width), math.nan)
    if len(t) == 0:
        return out
    values = values.reshape(len(t), width)
    inside = (grid >= t[0]) & (grid <= t[-1])
    for j in range(values.shape[1]):
        out[inside, j] = np.interp(grid[inside], t, values[:, j])
    return out


def value_before(t: FloatArray, values: FloatArray, at: float) -> FloatArray:
    """The last sample strictly before ``at`` (the first sample when none is)."""
    k = int(np.searchsorted(t, at, side="left")) - 1
    row: FloatArray = values[max(k, 0)]
    return row
