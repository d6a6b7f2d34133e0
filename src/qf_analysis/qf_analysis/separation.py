"""Separation of the agents and of the formations: distances and altitude gaps.

Positions are time-aligned on a common grid (:data:`~qf_analysis.sampling.ALIGN_DT`)
by linear interpolation before they are compared. Footprints follow the plan
checks of ``qf_mission``: the convex hull in X-Y of a formation's
positions grown by a margin.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from qf_mission import footprint, footprints_overlap

from .data import FloatArray
from .sampling import ALIGN_DT, resample, time_grid

IN_FLIGHT_ALTITUDE = 1.0
"""Height above which an agent counts as flying for the in-flight minimum distance [m; world z]."""


@dataclass(frozen=True)
class MinDistance:
    """Closest approach of two agents on the aligned grid.

    :ivar distance: [m] (NaN when no two agents overlap in time).
    :ivar agents: the pair, lower number first (``None`` when NaN).
    :ivar t: grid time of the closest approach [s] (same time base as the input).
    :ivar per_pair: (a, b) -> closest distance of that pair [m].
    """

    distance: float
    agents: tuple[int, int] | None
    t: float
    per_pair: dict[tuple[int, int], float]


def min_pairwise_distance(positions: Mapping[int, tuple[FloatArray, FloatArray]],
                          dt: float = ALIGN_DT, min_altitude: float | None = None) -> MinDistance:
    """Minimum distance between any two agents, positions time-aligned on a ``dt`` grid.

    :param positions: agent -> (t [s], position (N, 3) [m]).
    :param dt: grid step [s].
    :param min_altitude: when given, only instants with both agents at least this high
        [m; world z] count (in flight, not parked on the ground).
    """
    agents = sorted(a for a, (t, _) in positions.items() if len(t))
    grid = time_grid((positions[a][0] for a in agents), dt)
    aligned = {a: resample(grid, *positions[a]) for a in agents}
    best, pair, when = math.inf, None, math.nan
    per_pair: dict[tuple[int, int], float] = {}
    for i, a in enumerate(agents):
        for b in agents[i + 1:]:
            d = np.linalg.norm(aligned[a] - aligned[b], axis=1)
            ok = np.isfinite(d)
            if min_altitude is not None:
                ok &= (aligned[a][:, 2] >= min_altitude) & (aligned[b][:, 2] >= min_altitude)
            if not np.any(ok):
                continue
            k = int(np.nanargmin(np.where(ok, d, np.inf)))
            per_pair[(a, b)] = float(d[k])
            if d[k] < best:
                best, pair, when = float(d[k]), (a, b), float(grid[k])
    return MinDistance(best if pair else math.nan, pair, when, per_pair)


@dataclass(frozen=True)
class AltitudeSeparation:
    """Vertical gap between two formations' virtual leaders over time.

    :ivar formations: the two formations (a, b).
    :ivar t: grid [s], (G,).
    :ivar gap: z_a - z_b [m], (G,) (NaN where one is unknown).
    :ivar min_abs: min |gap| [m].
    :ivar t_min: when [s].
    :ivar mean_abs: mean |gap| [m].
    """

    formations: tuple[int, int]
    t: FloatArray
    gap: FloatArray
    min_abs: float
    t_min: float
    mean_abs: float


def altitude_separation(formations: tuple[int, int], t_a: FloatArray, z_a: FloatArray,
                        t_b: FloatArray, z_b: FloatArray,
                        dt: float = ALIGN_DT) -> AltitudeSeparation:
    """z_a - z_b on a common ``dt`` grid [m], from two altitude series (t [s], z [m])."""
    grid = time_grid([t_a, t_b], dt)
    gap = resample(grid, t_a, z_a)[:, 0] - resample(grid, t_b, z_b)[:, 0]
    ok = np.isfinite(gap)
    if not np.any(ok):
        return AltitudeSeparation(formations, grid, gap, math.nan, math.nan, math.nan)
    k = int(np.argmin(np.where(ok, np.abs(gap), np.inf)))
    return AltitudeSeparation(formations, grid, gap, float(abs(gap[k])), float(grid[k]),
                              float(np.mean(np.abs(gap[ok]))))


def formations_overlap(positions_a: Sequence[FloatArray], positions_b: Sequence[FloatArray],
                       margin: float) -> npt.NDArray[np.bool_]:
    """Per grid time, whether two formations' footprints overlap horizontally.

    A footprint is the convex hull in X-Y of the formation's measured positions,
    grown by ``margin`` (``qf_mission.footprint``, the same rule as
    the plan checks); agents without a position at that time are left out.

    :param positions_a: one (G, 3) array per agent of the first formation [m], NaN where
        unknown.
    :param positions_b: the same for the second formation.
    :param margin: footprint margin [m].
    :return: (G,) booleans; False where a formation has no known position.
    """
    a = np.stack(positions_a, axis=1) if positions_a else np.zeros((0, 0, 3))
    b = np.stack(positions_b, axis=1) if positions_b else np.zeros((0, 0, 3))
    out = np.zeros(min(len(a), len(b)), dtype=bool)
    for k in range(len(out)):
        pa = a[k][np.all(np.isfinite(a[k]), axis=1)]
        pb = b[k][np.all(np.isfinite(b[k]), axis=1)]
        if len(pa) and len(pb):
            out[k] = footprints_overlap(footprint(np.zeros(3), pa, margin),
                                        footprint(np.zeros(3), pb, margin))
    return out
