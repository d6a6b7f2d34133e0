"""Failover events: changes of an agent's command source and of a station's covering.

From the agents' status (``command_source``, ``station``, ``command_age``) and the
stations' heartbeats (``covering``); times are in the time base given (bag time
[s] in :mod:`qf_analysis.metrics`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from qf_core.vocabulary import CommandSource

from .data import FloatArray

FIRST_COMMAND = "first_command"
"""Switch kind: from ``none`` before any command."""
FAILOVER = "failover"
"""Switch kind: any later change of source or station."""


@dataclass(frozen=True)
class SourceSwitch:
    """A change of an agent's command source or commanding station.

    :ivar t: time of the first status with the new source [s].
    :ivar kind: :data:`FIRST_COMMAND` or :data:`FAILOVER`.
    :ivar delay: t minus the receive time of the last command in use before the switch
        (``t_prev - command_age_prev`` of the last status with the old source) [s];
        NaN when the old source had no command. Resolution: one status period.
    :ivar uplink_silence: t minus the last uplink message recorded before the switch [s],
        for switches away from ``ground_station`` (NaN otherwise or when unknown).
    """

    agent: int
    t: float
    from_source: str
    to_source: str
    from_station: str
    to_station: str
    kind: str
    delay: float
    uplink_silence: float = math.nan


def _silence(heard: FloatArray | None, t: float) -> float:
    """``t`` minus the last time in ``heard`` (sorted) before it [s]; NaN when none."""
    if heard is None or not len(heard):
        return math.nan
    j = int(np.searchsorted(heard, t, side="left")) - 1
    return float(t - heard[j]) if j >= 0 else math.nan


def source_switches(t: FloatArray, source: Sequence[str], station: Sequence[str],
                    command_age: FloatArray, *, agent: int = 0,
                    uplink_t: FloatArray | None = None) -> list[SourceSwitch]:
    """Every change of (command_source, station) in an agent's status series.

    :param t: status times [s], sorted, (K,).
    :param source: ``command_source`` per status.
    :param station: ``station`` per status.
    :param command_age: ``command_age`` per status [s].
    :param agent: the agent, for the result.
    :param uplink_t: times of the agent's recorded uplink messages [s], to measure the silence.
    """
    out: list[SourceSwitch] = []
    commanded = False
    for k in range(len(t)):
        if k == 0:
            commanded = source[0] != CommandSource.NONE
            continue
        if source[k] == source[k - 1] and station[k] == station[k - 1]:
            continue
        kind = FAILOVER if commanded else FIRST_COMMAND
        age = float(command_age[k - 1])
        had_command = source[k - 1] != CommandSource.NONE and math.isfinite(age)
        delay = float(t[k] - (t[k - 1] - age)) if had_command else math.nan
        silence = (_silence(uplink_t, float(t[k]))
                   if source[k - 1] == CommandSource.GROUND_STATION else math.nan)
        out.append(SourceSwitch(agent, float(t[k]), str(source[k - 1]), str(source[k]),
                                str(station[k - 1]), str(station[k]), kind, delay, silence))
        commanded = commanded or source[k] != CommandSource.NONE
    return out


@dataclass(frozen=True)
class CoveringChange:
    """A change in what a station commands, from its heartbeats.

    :ivar formation: the station's own formation.
    :ivar t: time of the first heartbeat with the new covering [s].
    :ivar kind: ``start`` (own formation, first time), ``takeover`` (a peer's formation
        added), ``handback`` (a peer's formation removed), ``suspend`` (own removed),
        ``resume`` (own added again).
    :ivar peer_silence: for a takeover, t minus the last heartbeat of the peer's station
        before it [s] (NaN when unknown).
    """

    formation: int
    t: float
    before: tuple[int, ...]
    after: tuple[int, ...]
    kind: str
    formations: tuple[int, ...]
    note: str
    peer_silence: float = math.nan


def covering_changes(formation: int, t: FloatArray, covering: Sequence[tuple[int, ...]],
                     notes: Sequence[str] = (),
                     peer_heartbeats: Mapping[int, FloatArray] | None = None,
                     ) -> list[CoveringChange]:
    """The covering changes of the station of ``formation``, one entry per added/removed kind.

    :param t: heartbeat times [s], sorted.
    :param covering: covered formations per heartbeat.
    :param notes: heartbeat notes (the note of the changing heartbeat is kept).
    :param peer_heartbeats: formation -> heartbeat times of that formation's own station [s].
    """
    out: list[CoveringChange] = []
    had_own = False
    previous: tuple[int, ...] = ()
    for k in range(len(t)):
        now = tuple(sorted(covering[k]))
        if k > 0 and now == previous:
            continue
        added, removed = set(now) - set(previous), set(previous) - set(now)
        note = str(notes[k]) if k < len(notes) else ""
        groups: list[tuple[str, tuple[int, ...]]] = []
        if formation in added:
            groups.append(("resume" if had_own else "start", (formation,)))
        if formation in removed:
            groups.append(("suspend", (formation,)))
        if added - {formation}:
            groups.append(("takeover", tuple(sorted(added - {formation}))))
        if removed - {formation}:
            groups.append(("handback", tuple(sorted(removed - {formation}))))
        for kind, which in groups:
            silence = math.nan
            if kind == "takeover" and peer_heartbeats:
                silence = _silence(peer_heartbeats.get(which[0]), float(t[k]))
            out.append(CoveringChange(formation, float(t[k]), previous, now, kind, which, note,
                                      silence))
        had_own = had_own or formation in now
        previous = now
    return out


def is_failover(changes: Iterable[CoveringChange], switches: Iterable[SourceSwitch]) -> bool:
    """True when the run had a source change after the first command, or a station change
    but the start."""
    return (any(s.kind == FAILOVER for s in switches)
            or any(c.kind != "start" for c in changes))
