"""Formation error: RMS and largest ``||position - commanded slot||`` per phase.

The error comes from the agents' own status (``AgentStatus.formation_error`` [m;
world frame]); samples without a command mean nothing and are left out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from qf_core.vocabulary import AgentMode

from .data import FloatArray, StrArray

UNCOMMANDED_MODES: Final = (AgentMode.WAITING,)
"""Agent modes without a command: their formation error means nothing."""


@dataclass(frozen=True)
class ErrorStats:
    """RMS and largest norm of a vector error over samples.

    :ivar rms: sqrt(mean ||e||^2) [m].
    :ivar max: max ||e|| [m].
    :ivar samples: number of samples used.
    """

    rms: float
    max: float
    samples: int


def error_stats(error: FloatArray) -> ErrorStats:
    """RMS and max of ``||e||_2`` over the finite rows of ``error`` (N, 3) [m]."""
    if len(error) == 0:
        return ErrorStats(math.nan, math.nan, 0)
    e = np.asarray(error, dtype=float).reshape(len(error), -1)
    e = e[np.all(np.isfinite(e), axis=1)]
    if len(e) == 0:
        return ErrorStats(math.nan, math.nan, 0)
    norm2 = np.sum(e * e, axis=1)
    return ErrorStats(float(np.sqrt(np.mean(norm2))), float(np.sqrt(np.max(norm2))), len(e))


def commanded(mode: Sequence[str] | StrArray) -> npt.NDArray[np.bool_]:
    """Per sample, whether the agent had a command (mode not in :data:`UNCOMMANDED_MODES`)."""
    return ~np.isin(np.asarray(mode, dtype=object), UNCOMMANDED_MODES)


def error_stats_by_phase(phase: Sequence[str] | StrArray, error: FloatArray,
                         mode: Sequence[str] | StrArray | None = None) -> dict[str, ErrorStats]:
    """:func:`error_stats` per phase, in order of first appearance.

    Samples with an empty phase, or (when ``mode`` is given) a mode in
    :data:`UNCOMMANDED_MODES`, are left out.
    """
    phases = np.asarray(phase, dtype=object)
    keep = phases != ""
    if mode is not None:
        keep &= commanded(mode)
    out: dict[str, ErrorStats] = {}
    for p in dict.fromkeys(phases[keep]):
        out[str(p)] = error_stats(np.asarray(error)[keep & (phases == p)])
    return out
