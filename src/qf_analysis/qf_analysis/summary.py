"""The run summary printed by ``tools/run_mission.py``, from the recorded bag.

Only the agents' status, the stations' heartbeats and the control messages are
read (:data:`qf_analysis.loading.SUMMARY_STREAMS`, no odometry), so the summary
is ready seconds after a run. The control rate and the missed control periods
come from the control stamps against the agent's control period; the overrun (an
agent below the control rate its design is stable at, ``AgentStatus.mode``
``overrun``) and the lowest rate achieved from the agents' own status. :func:`summarize` gives a
:class:`RunSummary` (written as ``summary.json`` with :meth:`RunSummary.to_dict`),
:func:`render` the table.

The numbers follow the messages in the order they were received: the final
values are those of each agent's last status; the minimum distance is taken at
every status, between the position it reports and the last position reported by
every other agent [m; world frame].

Messages that cannot be decoded are left out of every number and counted per
topic (``skipped_messages``, with the reason of the first in ``skipped_reasons``);
the summary is that of the messages that could be read.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Final

import numpy as np

from qf_core.vocabulary import AgentMode, Phase

from .data import FloatArray, RunData, StrArray
from .loading import SUMMARY_STREAMS, load_run

FORMATION_PHASES: Final = (Phase.TRACK, Phase.SWEEP, Phase.HOVER, Phase.DONE)
"""Phases during which the formation is expected to hold its geometry."""
CONTROL_PERIOD: Final = 0.01
"""The agents' control period T [s] (``control_rate`` 100 Hz, the default)."""


@dataclass
class QuadSummary:
    """How one quadcopter ended the run.

    :ivar agent: global quadcopter number.
    :ivar formation: its formation.
    :ivar scheme: control scheme of its last status.
    :ivar final_formation_error: ``||formation_error||`` of its last status [m].
    :ivar max_formation_error_after_join: largest ``||formation_error||`` while tracking
        in :data:`FORMATION_PHASES` [m]; NaN when it never was.
    :ivar final_mode: mode of its last status.
    :ivar final_source: command source of its last status.
    :ivar sources_used: command sources in the order first used.
    :ivar control_rate_hz: control messages per second of stamps, first to last [Hz];
        NaN with fewer than two.
    :ivar missed_control_periods: control periods between the first and the last
        control without a control message (stamp gaps of more than one period).
    :ivar min_stable_rate_hz: the lowest control rate its design is stable at, as it
        reports it [Hz]; NaN when it does not (a bag recorded before the field).
    :ivar lowest_control_rate_hz: the lowest control rate it reported achieving over its
        rate window [Hz]; NaN when it reported none.
    :ivar overrun_seconds: time its status said ``overrun`` [s]: each such status counts
        until the next one (the last one a typical status period).
    :ivar first_overrun_s: stamp of its first ``overrun`` status [s since the bag's first
        message]; NaN when it was never in overrun.
    """

    agent: int
    formation: int
    scheme: str
    final_formation_error: float
    max_formation_error_after_join: float
    final_mode: str
    final_source: str
    sources_used: list[str] = field(default_factory=list)
    control_rate_hz: float = math.nan
    missed_control_periods: int = 0
    min_stable_rate_hz: float = math.nan
    lowest_control_rate_hz: float = math.nan
    overrun_seconds: float = 0.0
    first_overrun_s: float = math.nan


@dataclass
class RunSummary:
    """The summary of a run.

    :ivar quads: one entry per quadcopter with a status, by number.
    :ivar min_distance: least distance between two quadcopters' reported positions [m]
        (NaN with fewer than two).
    :ivar min_distance_pair: the two quadcopters, lower number first (None when NaN).
    :ivar stations: formation -> the notes of its station's changes, in order.
    :ivar clock: ``wall`` or ``lockstep``, the clock flown (``run_mission.py --clock``);
        '' unknown.
    :ivar layout: the process layout (``run_mission.py --layout``); '' unknown.
    :ivar real_time_factor: sim seconds per wall second over the flight; NaN unknown.
    :ivar skipped_messages: topic -> messages read for the summary that could not be
        decoded and were left out.
    :ivar skipped_reasons: topic -> why the first of them could not be decoded, and when
        (bag time [s]).
    :ivar file_notes: damage the reader found in the bag's files (read with rosbags instead).
    :ivar clock_requested: ``auto``, ``wall`` or ``lockstep`` as asked; '' unknown.
    :ivar clock_reason: why this clock (for ``auto``: what was measured against what).
    :ivar clock_measurement: the figures of the start-up measurement
        (:meth:`qf_bringup.clock_choice.ClockChoice.measurement`); empty without one.
    """

    quads: list[QuadSummary]
    min_distance: float
    min_distance_pair: tuple[int, int] | None
    stations: dict[int, list[str]]
    clock: str = ""
    layout: str = ""
    real_time_factor: float = math.nan
    skipped_messages: dict[str, int] = field(default_factory=dict)
    skipped_reasons: dict[str, str] = field(default_factory=dict)
    file_notes: list[str] = field(default_factory=list)
    clock_requested: str = ""
    clock_reason: str = ""
    clock_measurement: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, object]:
        """The summary as plain data (``summary.json``)."""
        return asdict(self)


def _norm(v: FloatArray) -> FloatArray:
    """Euclidean norm of the rows of (N, 3) ``v``."""
    norm: FloatArray = np.sqrt(v[:, 0] ** 2 + v[:, 1] ** 2 + v[:, 2] ** 2)
    return norm


def control_periods(stamps: FloatArray, period: float = CONTROL_PERIOD) -> tuple[float, int]:
    """Rate [Hz] and missed periods of control messages stamped ``stamps`` [s].

    :return: messages per second from the first stamp to the last (NaN with fewer
        than two) and the periods in between that have no message.
    """
    t = np.sort(np.asarray(stamps, dtype=float))
    if len(t) < 2 or t[-1] <= t[0]:
        return math.nan, 0
    gaps = np.rint(np.diff(t) / period).astype(int)
    return float((len(t) - 1) / (t[-1] - t[0])), int(np.sum(np.maximum(gaps - 1, 0)))


def overrun_time(t: FloatArray, mode: StrArray) -> tuple[float, float]:
    """Time in ``overrun`` and when it began, from statuses stamped ``t`` [s] (sorted).

    :return: (seconds in overrun: each overrun status until the next status, the last
        one the median status period; the stamp of the first overrun status, NaN when
        none).
    """
    over = np.asarray(mode == AgentMode.OVERRUN, dtype=bool)
    if not over.any():
        return 0.0, math.nan
    gaps = np.diff(t)
    last = float(np.median(gaps)) if len(gaps) else 0.0
    held = np.append(gaps, last)
    return float(np.sum(held[over])), float(t[over][0])


def _lowest(values: FloatArray) -> float:
    finite = values[np.isfinite(values)]
    return float(np.min(finite)) if len(finite) else math.nan


def _quad_summary(run: RunData, agent: int) -> QuadSummary:
    q = run.quads[agent]
    s = q.status
    r = np.argsort(s.receive_t, kind="stable")  # receive order
    last = int(r[-1])
    tracking = np.isin(s.phase[r], FORMATION_PHASES) & (s.mode[r] == AgentMode.TRACKING)
    worst = math.nan  # never tracking in those phases
    if np.any(tracking):
        errors = _norm(s.formation_error[r][tracking])
        errors = errors[~np.isnan(errors)]  # a NaN error does not count
        worst = max(0.0, float(np.max(errors))) if len(errors) else 0.0
    rate, missed = control_periods(q.control.stamp)
    overrun, first_overrun = overrun_time(s.t, s.mode)
    return QuadSummary(
        agent=agent, formation=q.formation, scheme=str(s.scheme[last]),
        final_formation_error=float(_norm(s.formation_error[last:last + 1])[0]),
        max_formation_error_after_join=worst, final_mode=str(s.mode[last]),
        final_source=str(s.source[last]),
        sources_used=[str(x) for x in dict.fromkeys(s.source[r])],
        control_rate_hz=rate, missed_control_periods=missed,
        min_stable_rate_hz=float(s.min_stable_rate[last]), lowest_control_rate_hz=_lowest(
            s.control_rate), overrun_seconds=overrun, first_overrun_s=first_overrun)


def _min_distance(run: RunData, agents: list[int]) -> tuple[float, tuple[int, int] | None]:
    """Least distance at any status to the others' last reported positions, and the pair."""
    if len(agents) < 2:
        return math.nan, None
    t = np.concatenate([run.quads[a].status.receive_t for a in agents])
    who = np.concatenate([np.full(len(run.quads[a].status.t), a) for a in agents])
    p = np.concatenate([run.quads[a].status.position for a in agents])
    order = np.argsort(t, kind="stable")
    who, p = who[order], p[order]
    known = np.all(np.isfinite(p), axis=1)
    who, p = who[known], p[known]
    heard = list(dict.fromkeys(who.tolist()))  # in the order first heard, as ties resolve
    if len(heard) < 2:
        return math.nan, None
    rows = np.arange(len(who))
    latest = np.full((len(who), len(heard), 3), math.nan)  # others' last position, per status
    for j, agent in enumerate(heard):
        own = rows[who == agent]
        previous = np.searchsorted(own, rows, side="right") - 1  # its last status so far
        latest[previous >= 0, j] = p[own[previous[previous >= 0]]]
    d = np.linalg.norm(latest - p[:, None, :], axis=2)
    d[rows, [heard.index(a) for a in who.tolist()]] = math.nan  # not to itself
    if np.all(np.isnan(d)):
        return math.nan, None
    k, j = (int(i) for i in np.unravel_index(int(np.nanargmin(d)), d.shape))
    a, b = int(who[k]), heard[j]
    return float(d[k, j]), (min(a, b), max(a, b))


def summarize(bag: Path) -> RunSummary:
    """The summary of the run recorded in the bag folder ``bag``.

    :raises qf_bag.errors.BagError: when ``bag`` is not a readable bag.
    """
    run = load_run(bag, SUMMARY_STREAMS)
    agents = [a for a, q in sorted(run.quads.items()) if len(q.status.t)]
    distance, pair = _min_distance(run, agents)
    heartbeats = sorted((s.t[0], f) for f, s in run.stations.items() if len(s.t))
    stations: dict[int, list[str]] = {}
    for _, formation in heartbeats:
        notes = [str(n) for n in run.stations[formation].note if n]
        stations[formation] = [n for k, n in enumerate(notes) if k == 0 or n != notes[k - 1]]
    skipped = run.skipped
    reasons = {topic: f"at {(t_ns - run.start_ns) * 1e-9:.3f} s: {why}"
               for topic, (t_ns, why) in sorted(skipped.first.items())}
    return RunSummary([_quad_summary(run, a) for a in agents], distance, pair, stations,
                      skipped_messages=dict(sorted(skipped.counts.items())),
                      skipped_reasons=reasons, file_notes=list(run.file_notes))


def render(summary: RunSummary) -> str:
    """The summary as a table, one line per quadcopter, the minimum distance, and the
    messages skipped because they could not be decoded (one line per topic)."""
    lines = []
    if summary.clock:
        lines.append(f"clock {summary.clock}, layout {summary.layout or '?'}, "
                     f"real-time factor {summary.real_time_factor:.2f}")
    if summary.clock_reason:
        lines.append(f"clock {summary.clock_requested or '?'}: {summary.clock_reason}")
    lines.append("quad  formation  scheme           final error [m]  max error after join [m]  "
                 "mode      control [Hz]  missed  sources")
    for q in summary.quads:
        lines.append(
            f"quad{q.agent:<2d} {q.formation:^9d}  {q.scheme:<16s} "
            f"{q.final_formation_error:15.3f}  "
            f"{q.max_formation_error_after_join:24.3f}  {q.final_mode:<9s} "
            f"{q.control_rate_hz:12.1f}  {q.missed_control_periods:6d}  "
            f"{', '.join(q.sources_used)}")
    lines += [f"OVERRUN quad{q.agent}: {q.overrun_seconds:.1f} s below its minimum stable "
              f"control rate {q.min_stable_rate_hz:.1f} Hz from {q.first_overrun_s:.1f} s "
              f"(bag time), down to {q.lowest_control_rate_hz:.1f} Hz; it ended {q.final_mode}"
              for q in summary.quads if q.overrun_seconds > 0.0]
    if summary.min_distance_pair:
        a, b = summary.min_distance_pair
        lines.append(f"minimum distance between quadcopters: {summary.min_distance:.2f} m "
                     f"(quad{a}, quad{b})")
    if summary.skipped_messages:
        lines.append(f"skipped {sum(summary.skipped_messages.values())} messages that could not "
                     "be decoded (left out of the summary):")
        lines += [f"  {topic}: {count} (first {summary.skipped_reasons.get(topic, '?')})"
                  for topic, count in summary.skipped_messages.items()]
    lines += [f"bag file damaged: {note}" for note in summary.file_notes]
    return "\n".join(lines)
