"""Legs and phases of a formation's mission, from the mission file or the recording.

The step metrics are taken per leg boundary and the formation error and control
effort per phase. Legs come from the mission copied into the bag folder when
there is one, else from the phases recorded on the uplinks (or in the agents'
status). All times here are mission times [s] of the formation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from qf_core.vocabulary import Phase

from .data import FloatArray, RunData, empty
from .sampling import value_before

MIN_STEP = 0.5
"""Smallest command change on one axis that gets step metrics [m]."""


@dataclass(frozen=True)
class LegSpec:
    """One leg as the metrics see it (mission time).

    :ivar index: position in the plan (0: join).
    :ivar phase: join, track, sweep or hover.
    :ivar start: mission time the leg begins [s].
    :ivar end: mission time the leg ends [s].
    :ivar moves: per axis x, y, z: whether the command moves on that axis during the leg.
    :ivar blend: the VL's speed ramp at each end of a track leg [s] (the planner's
        ``Leg.blend``, feed-forward formations); 0 when the leg has none or is unknown.
    """

    index: int
    phase: str
    start: float
    end: float
    moves: tuple[bool, bool, bool]
    blend: float = 0.0


@dataclass(frozen=True)
class PhaseSegment:
    """A stretch of mission time with one phase, [start, end) [s]."""

    phase: str
    start: float
    end: float


def legs_from_plan(plan: Any, eps: float = 1e-9) -> list[LegSpec]:
    """:class:`LegSpec` of a mission's ``FormationPlan`` (``qf_mission``).

    An axis moves when the leg's end differs from its start by more than ``eps`` [m];
    a sweep moves in X-Y whatever its ends (the sinusoid is across the leg).
    """
    legs = []
    for index, leg in enumerate(plan.legs):
        delta = np.abs(np.asarray(leg.end, dtype=float) - np.asarray(leg.start, dtype=float)) > eps
        if leg.phase == Phase.SWEEP:
            delta[:2] = True
        legs.append(LegSpec(index, leg.phase, float(leg.start_time), float(leg.end_time),
                            (bool(delta[0]), bool(delta[1]), bool(delta[2])),
                            float(getattr(leg, "blend", 0.0))))
    return legs


def phase_segments(mission_time: FloatArray, phase: Sequence[str]) -> list[PhaseSegment]:
    """Contiguous stretches of one phase, from samples (mission time [s], phase).

    Samples are sorted by time first; a segment ends where the next one starts
    (the last one at its last sample). Empty phases are ignored.
    """
    mt = np.asarray(mission_time, dtype=float)
    order = np.argsort(mt, kind="stable")
    phases = np.asarray(phase, dtype=object)[order]
    times = mt[order]
    named = phases != ""
    phases, times = phases[named], times[named]
    if not len(phases):
        return []
    first = np.flatnonzero(np.r_[True, phases[1:] != phases[:-1]])
    ends = np.r_[times[first[1:]], times[-1]]
    return [PhaseSegment(str(phases[k]), float(times[k]), float(end))
            for k, end in zip(first, ends)]


def legs_from_segments(segments: Sequence[PhaseSegment], t_vl: FloatArray, vl: FloatArray,
                       min_step: float = MIN_STEP) -> list[LegSpec]:
    """Legs when the mission is unknown: one per phase segment (``done`` excluded).

    An axis moves when the VL moved on it by >= ``min_step`` [m] from just before
    the segment (a step at the boundary counts) to its end.

    :param t_vl: mission times of the VL commands [s], sorted, (J,).
    :param vl: VL positions [m; world], (J, 3).
    """
    legs = []
    for index, seg in enumerate(s for s in segments if s.phase != Phase.DONE):
        if len(t_vl):
            a = value_before(t_vl, vl, seg.start)
            b = np.array([np.interp(seg.end, t_vl, vl[:, i]) for i in range(3)])
            moved = np.abs(b - a) >= min_step
        else:
            moved = np.zeros(3, dtype=bool)
        if seg.phase == Phase.SWEEP:
            moved[:2] = True
        legs.append(LegSpec(index, seg.phase, seg.start, seg.end,
                            (bool(moved[0]), bool(moved[1]), bool(moved[2]))))
    return legs


# --------------------------------------------------------------------------
# Of a run
# --------------------------------------------------------------------------

def formation_commands(run: RunData, formation: int) -> tuple[FloatArray, FloatArray]:
    """The formation's VL commands as received on its uplinks, sorted by mission time.

    :return: (mission time [s], (J,); VL position [m; world], (J, 3)).
    """
    series = [run.quads[a].uplink for a in run.agents_of(formation)]
    if not any(len(s.t) for s in series):
        return empty(), empty(3)
    mt = np.concatenate([s.mission_time for s in series])
    pos = np.concatenate([s.position for s in series])
    order = np.argsort(mt, kind="stable")
    return mt[order], pos[order]


def formation_phases(run: RunData, formation: int) -> list[PhaseSegment]:
    """Phase segments of ``formation`` in mission time, from its uplinks (else its status)."""
    series = [run.quads[a].uplink for a in run.agents_of(formation)]
    if any(len(s.t) for s in series):
        mt = np.concatenate([s.mission_time for s in series])
        phases = list(np.concatenate([s.phase for s in series]))
        return phase_segments(mt, phases)
    statuses = [run.quads[a].status for a in run.agents_of(formation)]
    if any(len(s.t) for s in statuses):
        mt = run.mission_time(formation, np.concatenate([s.t for s in statuses]))
        return phase_segments(mt, list(np.concatenate([s.phase for s in statuses])))
    return []


def formation_legs(run: RunData, formation: int) -> tuple[list[LegSpec], str]:
    """The legs of ``formation`` and where they came from (``mission`` or ``phases``)."""
    if run.mission is not None:
        try:
            return legs_from_plan(run.mission.formation(formation)), "mission"
        except KeyError:
            pass
    segments = formation_phases(run, formation)
    t_vl, vl = formation_commands(run, formation)
    return legs_from_segments(segments, t_vl, vl), "phases"
