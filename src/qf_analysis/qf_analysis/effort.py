"""Control effort: ``int ||U||^2 dt`` and the peak ``||U||`` (the paper's Fig. 8).

U = (u - m g [N], tau_yaw, tau_pitch, tau_roll [rad/s^2]) mixes units, so the
numbers do too; they compare the two schemes on the same mission.
"""

from __future__ import annotations

import math

import numpy as np

from .data import FloatArray


def control_energy(t: FloatArray, u: FloatArray, t_from: float = -math.inf,
                   t_to: float = math.inf) -> float:
    """``int ||U||^2 dt`` by the trapezoid rule over the samples in [t_from, t_to].

    :param t: sample times [s], increasing, (M,).
    :param u: control vectors, (M, n) (mixed units: N and rad/s^2, so the result is too).
    :param t_from: start of the interval [s].
    :param t_to: end of the interval [s].
    :return: the integral [unit^2 s]; 0 with fewer than two samples.
    """
    t = np.asarray(t, dtype=float)
    if len(t) < 2:
        return 0.0
    u = np.asarray(u, dtype=float).reshape(len(t), -1)
    keep = (t >= t_from) & (t <= t_to)
    t, u = t[keep], u[keep]
    if len(t) < 2:
        return 0.0
    sq = np.sum(u * u, axis=1)
    return float(np.sum(0.5 * (sq[1:] + sq[:-1]) * np.diff(t)))


def peak_norm(u: FloatArray) -> float:
    """Largest ``||U||_2`` of the rows of ``u`` (NaN when empty)."""
    u = np.asarray(u, dtype=float)
    return float(np.max(np.linalg.norm(u, axis=1))) if len(u) else math.nan
