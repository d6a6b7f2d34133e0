"""Every metric of a recorded run, as the JSON-ready dict of ``metrics.json``.

:func:`run_metrics` applies the pure metric functions (step response, formation
error, effort, separation, failover) to a :class:`~qf_analysis.data.RunData`; its
docstring gives the schema.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any

import numpy as np

from qf_core.checks import is_finite_number

from .data import MissionClock, RunData
from .effort import control_energy, peak_norm
from .failover import (
    CoveringChange,
    SourceSwitch,
    covering_changes,
    is_failover,
    source_switches,
)
from .formation_error import commanded, error_stats_by_phase
from .legs import formation_legs, formation_phases
from .sampling import ALIGN_DT, resample
from .separation import (
    IN_FLIGHT_ALTITUDE,
    AltitudeSeparation,
    altitude_separation,
    formations_overlap,
    min_pairwise_distance,
)
from .step_response import leg_steps
from .sweep import sweep_rows
from .tracking import formation_tracking

SCHEMA = 1
"""Version of the ``metrics.json`` layout."""
OVERLAP_DT = 0.25
"""Step of the grid on which footprint overlap is tested [s] (a hull per formation per step)."""
DEFAULT_FOOTPRINT_MARGIN = 5.0
"""Footprint margin when the mission is unknown [m] (the shipped missions' value)."""


def _num(x: float) -> float | None:
    """A JSON number: NaN and inf become null."""
    return float(x) if is_finite_number(x) else None


def _clean(obj: Any) -> Any:
    if isinstance(obj, float):
        return _num(obj)
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.generic):
        return _clean(obj.item())
    return obj


def all_switches(run: RunData) -> list[SourceSwitch]:
    """:func:`~qf_analysis.failover.source_switches` of every agent, by time (bag time [s])."""
    out: list[SourceSwitch] = []
    for agent, q in sorted(run.quads.items()):
        s = q.status
        out += source_switches(s.t, list(s.source), list(s.station), s.command_age, agent=agent,
                               uplink_t=q.uplink.t if len(q.uplink.t) else None)
    return sorted(out, key=lambda x: x.t)


def all_covering_changes(run: RunData) -> list[CoveringChange]:
    """:func:`~qf_analysis.failover.covering_changes` of every station, by time (bag time [s])."""
    beats = {f: s.t for f, s in run.stations.items()}
    out: list[CoveringChange] = []
    for formation, s in sorted(run.stations.items()):
        out += covering_changes(formation, s.t, s.covering, list(s.note), beats)
    return sorted(out, key=lambda x: x.t)


def _overlapping_gap(run: RunData, sep: AltitudeSeparation) -> dict[str, Any] | None:
    """Least |gap| while the formations' footprints overlap (None when they never do)."""
    stride = max(1, int(round(OVERLAP_DT / ALIGN_DT)))
    grid, gap = sep.t[::stride], sep.gap[::stride]
    margin = float(getattr(run.mission, "footprint_margin", DEFAULT_FOOTPRINT_MARGIN))
    fa, fb = sep.formations
    overlap = formations_overlap(
        [resample(grid, run.quads[a].odom.t, run.quads[a].odom.position)
         for a in run.agents_of(fa)],
        [resample(grid, run.quads[b].odom.t, run.quads[b].odom.position)
         for b in run.agents_of(fb)], margin)
    ok = overlap & np.isfinite(gap)
    if not np.any(ok):
        return None
    k = int(np.argmin(np.where(ok, np.abs(gap), np.inf)))
    return {"min_abs_m": float(abs(gap[k])), "t": float(grid[k]),
            "mission_time": float(run.mission_time(fa, grid[k])),
            "seconds": float(np.count_nonzero(ok) * stride * ALIGN_DT),
            "footprint_margin_m": margin}


def _formations_and_steps(run: RunData, out: dict[str, Any]) -> None:
    """``formations``, ``step_response``, ``formation_error`` and ``control_effort``."""
    formations: dict[str, Any] = {}
    steps: list[dict[str, Any]] = []
    per_agent_err: list[dict[str, Any]] = []
    per_formation_err: list[dict[str, Any]] = []
    per_agent_u: list[dict[str, Any]] = []
    for formation in run.formations:
        legs, legs_from = formation_legs(run, formation)
        segments = formation_phases(run, formation)
        clock = run.clocks.get(formation, MissionClock(0.0))
        scheme = run.scheme_of(formation)
        formations[str(formation)] = {
            "scheme": scheme, "agents": run.agents_of(formation),
            "mission_clock_offset_s": clock.offset, "mission_clock_spread_s": clock.spread,
            "legs_from": legs_from, "legs": [asdict(leg) for leg in legs],
            "phases": [asdict(s) for s in segments]}
        f_phase: list[str] = []
        f_err: list[Any] = []
        for agent in run.agents_of(formation):
            q = run.quads[agent]
            s = q.status
            has_command = commanded(s.mode)  # a waiting agent reports no slot
            if len(q.odom.t) and np.any(has_command):
                for step in leg_steps(legs, run.mission_time(formation, q.odom.t),
                                      q.odom.position,
                                      run.mission_time(formation, s.t[has_command]),
                                      s.commanded[has_command], agent=agent,
                                      formation=formation, scheme=q.scheme):
                    m = step.metrics
                    steps.append({
                        "agent": agent, "formation": formation, "scheme": q.scheme,
                        "leg": step.leg, "phase": step.phase, "axis": step.axis,
                        "t_step": step.t_step, "t_end": step.t_end,
                        "y_initial": step.y_initial, "y_final": step.y_final,
                        "rise_time_s": m.rise_time, "overshoot_pct": m.overshoot,
                        "settling_time_s": m.settling_time, "final_error_m": m.final_error})
            keep = has_command & (s.phase != "")
            f_phase += list(s.phase[keep])
            f_err.append(s.formation_error[keep])
            for phase, st in error_stats_by_phase(list(s.phase), s.formation_error,
                                                  list(s.mode)).items():
                per_agent_err.append({"agent": agent, "formation": formation,
                                      "scheme": q.scheme, "phase": phase, "rms_m": st.rms,
                                      "max_m": st.max, "samples": st.samples})
            c = q.control
            per_phase: dict[str, float] = {}
            for seg in segments:
                a, b = seg.start + clock.offset, seg.end + clock.offset
                per_phase[seg.phase] = per_phase.get(seg.phase, 0.0) + control_energy(c.t, c.u,
                                                                                      a, b)
            per_agent_u.append({
                "agent": agent, "formation": formation, "scheme": q.scheme,
                "integral_u2": control_energy(c.t, c.u), "peak_u": peak_norm(c.u),
                "duration_s": float(c.t[-1] - c.t[0]) if len(c.t) > 1 else 0.0,
                "samples": len(c.t), "per_phase": per_phase})
        if f_err:
            for phase, st in error_stats_by_phase(f_phase, np.concatenate(f_err)).items():
                per_formation_err.append({"formation": formation, "scheme": scheme,
                                          "phase": phase, "rms_m": st.rms, "max_m": st.max,
                                          "samples": st.samples})
    out["formations"] = formations
    out["step_response"] = steps
    out["formation_error"] = {"per_agent": per_agent_err, "per_formation": per_formation_err}

    per_scheme: dict[str, Any] = {}
    for row in per_agent_u:
        entry = per_scheme.setdefault(row["scheme"] or "unknown",
                                      {"agents": [], "integral_u2_total": 0.0,
                                       "peak_u": math.nan})
        entry["agents"].append(row["agent"])
        entry["integral_u2_total"] += row["integral_u2"]
        if math.isfinite(row["peak_u"]):
            entry["peak_u"] = (row["peak_u"] if math.isnan(entry["peak_u"])
                               else max(entry["peak_u"], row["peak_u"]))
    for entry in per_scheme.values():
        entry["integral_u2_mean"] = entry["integral_u2_total"] / len(entry["agents"])
    out["control_effort"] = {"per_agent": per_agent_u, "per_scheme": per_scheme}


def _separation(run: RunData, out: dict[str, Any]) -> None:
    """``min_distance`` and ``altitude_separation``."""
    def when(agents: tuple[int, int] | None, t: float) -> float | None:
        return float(run.mission_time(run.quads[agents[0]].formation, t)) if agents else None

    tracks = {a: (q.odom.t, q.odom.position) for a, q in run.quads.items()}
    md = min_pairwise_distance(tracks)
    flying = min_pairwise_distance(tracks, min_altitude=IN_FLIGHT_ALTITUDE)
    out["min_distance"] = {
        "distance_m": md.distance, "agents": list(md.agents) if md.agents else None, "t": md.t,
        "mission_time": when(md.agents, md.t),
        "per_pair": {f"{a}-{b}": d for (a, b), d in sorted(md.per_pair.items())},
        "in_flight": {"min_altitude_m": IN_FLIGHT_ALTITUDE, "distance_m": flying.distance,
                      "agents": list(flying.agents) if flying.agents else None, "t": flying.t,
                      "mission_time": when(flying.agents, flying.t)}}

    out["altitude_separation"] = None
    with_leader = [f for f in run.formations if f in run.leaders and len(run.leaders[f].t)]
    if len(with_leader) >= 2:
        fa, fb = with_leader[0], with_leader[1]
        la, lb = run.leaders[fa], run.leaders[fb]
        sep = altitude_separation((fa, fb), la.t, la.position[:, 2], lb.t, lb.position[:, 2])
        out["altitude_separation"] = {
            "formations": [fa, fb], "min_abs_m": sep.min_abs, "t": sep.t_min,
            "mission_time": float(run.mission_time(fa, sep.t_min)), "mean_abs_m": sep.mean_abs,
            "required_m": getattr(run.mission, "min_altitude_separation", None),
            "while_overlapping": _overlapping_gap(run, sep)}


def _failover(run: RunData, out: dict[str, Any]) -> None:
    """``failover``."""
    switches = all_switches(run)
    changes = all_covering_changes(run)
    out["failover"] = {
        "any": is_failover(changes, switches),
        "source_switches": [{
            "agent": s.agent, "t": s.t,
            "mission_time": float(run.mission_time(run.quads[s.agent].formation, s.t)),
            "from_source": s.from_source, "to_source": s.to_source,
            "from_station": s.from_station, "to_station": s.to_station, "kind": s.kind,
            "delay_s": s.delay, "uplink_silence_s": s.uplink_silence} for s in switches],
        "station_changes": [{
            "formation": c.formation, "t": c.t,
            "mission_time": float(run.mission_time(c.formation, c.t)), "kind": c.kind,
            "formations": list(c.formations), "before": list(c.before),
            "after": list(c.after), "note": c.note, "peer_silence_s": c.peer_silence}
            for c in changes],
    }


def run_metrics(run: RunData) -> dict[str, Any]:
    """Every metric of the run as a JSON-ready dict (NaN -> null).

    Schema (times ``t`` in bag time [s since bag start], ``mission_time`` in the
    formation's mission time [s]):

    * ``schema``: 1; ``bag``; ``mission`` (name or null); ``mission_note``;
      ``duration_s``; ``start_time_ns``.
    * ``topics``: topic -> {type, count, rate_hz, max_gap_s} (rate and gap of the topics read).
    * ``skipped_messages``: topic -> messages of the topics read that could not be decoded
      (left out of every metric); ``skipped_reasons``: topic -> {t, reason} of the first;
      ``file_notes``: damage found in the bag's files (read with rosbags instead).
    * ``formations``: "F" -> {scheme, agents, mission_clock_offset_s, mission_clock_spread_s,
      legs_from, legs: [{index, phase, start, end, moves}], phases: [{phase, start, end}]}.
    * ``step_response``: [{agent, formation, scheme, leg, phase, axis, t_step, t_end,
      y_initial, y_final, rise_time_s, overshoot_pct, settling_time_s, final_error_m}].
    * ``formation_error``: {per_agent: [{agent, formation, scheme, phase, rms_m, max_m,
      samples}], per_formation: [{formation, scheme, phase, rms_m, max_m, samples}]}.
    * ``control_effort``: {per_agent: [{agent, formation, scheme, integral_u2, peak_u,
      duration_s, samples, per_phase: {phase: integral_u2}}], per_scheme: {scheme: {agents,
      integral_u2_total, integral_u2_mean, peak_u}}}.
    * ``tracking``: [{formation, scheme, feedforward, rms_m, max_m, steady_rms_m, samples,
      steady_samples, join_overshoot_pct, effort_track, hover_offset_m, offset_removed,
      settle_s}] (:mod:`.tracking`).
    * ``sweep``: [{formation, agent, scheme, feedforward, leg, period_s, amplitude_m,
      ratio_measured, ratio_predicted, lag_measured_deg, lag_predicted_deg}]
      (:mod:`.sweep`).
    * ``disturbance``: the mission's disturbance in words, or null (calm air).
    * ``min_distance``: {distance_m, agents, t, mission_time, per_pair: {"a-b": m}, in_flight:
      {min_altitude_m, distance_m, agents, t, mission_time}} (odometry time-aligned on
      ``ALIGN_DT``).
    * ``altitude_separation``: null or {formations, min_abs_m, t, mission_time, mean_abs_m,
      required_m (mission's min_altitude_separation or null), while_overlapping: null or
      {min_abs_m, t, mission_time, seconds, footprint_margin_m}} (VL altitudes; overlap of
      the footprints of the measured positions).
    * ``failover``: {any, source_switches: [{agent, t, mission_time, from_source, to_source,
      from_station, to_station, kind, delay_s, uplink_silence_s}], station_changes:
      [{formation, t, mission_time, kind, formations, before, after, note, peer_silence_s}]}.
    """
    nothing = (0, math.nan, math.nan)
    out: dict[str, Any] = {
        "schema": SCHEMA,
        "bag": str(run.path),
        "mission": getattr(run.mission, "name", None),
        "mission_note": run.mission_note,
        "duration_s": run.duration,
        "start_time_ns": run.start_ns,
        "topics": {topic: {"type": kind, "count": count,
                           "rate_hz": run.topic_stats.get(topic, nothing)[1],
                           "max_gap_s": run.topic_stats.get(topic, nothing)[2]}
                   for topic, (kind, count) in sorted(run.topic_counts.items())},
        "skipped_messages": dict(sorted(run.skipped.counts.items())),
        "skipped_reasons": {topic: {"t": (t_ns - run.start_ns) * 1e-9, "reason": why}
                            for topic, (t_ns, why) in sorted(run.skipped.first.items())},
        "file_notes": list(run.file_notes),
    }
    _formations_and_steps(run, out)
    out["tracking"] = [formation_tracking(run, f, out["step_response"],
                                          out["control_effort"]["per_agent"])
                       for f in run.formations]
    out["sweep"] = sweep_rows(run)
    disturbance = getattr(run.mission, "disturbance", None)
    out["disturbance"] = None if disturbance is None else disturbance.describe()
    _separation(run, out)
    _failover(run, out)
    result: dict[str, Any] = _clean(out)
    return result
