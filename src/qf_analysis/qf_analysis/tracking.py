"""Tracking of moving slots per formation: the feed-forward figures (pure, no rclpy).

Per formation, from the agents' own status (``AgentStatus.formation_error`` [m;
world frame]) in the moving legs (``track`` and ``sweep``):

* ``rms_m`` and ``max_m``: over every sample of the moving legs;
* ``steady_rms_m``: over the samples at least :data:`SETTLE` after the start of
  their leg and before the leader's final speed ramp (``LegSpec.blend``, track legs
  of feed-forward formations, docs/mission-format.md), i.e. at constant leader
  speed, without the transient of the speed step or ramp at the leg start;
* ``join_overshoot_pct``: the largest overshoot of the formation's agents on the
  join, within the join leg only (the step-response rows of leg 0 run on into the
  next leg that moves the axis, so they also see the coupling of a track leg's speed
  step): per agent and axis with a step of at least ``MIN_STEP``, the furthest the
  measured position goes past the slot, in % of the step from where the agent was
  when it got its first command;
* ``effort_track``: ∫ ‖Υ‖² dt over the moving legs, mean per agent;
* ``feedforward``: the mission's ``formations[i].feedforward`` (None when the bag
  has no mission file);
* ``hover_offset_m``: the norm of the mean formation error over the last
  :data:`HOLD_WINDOW` of the hover legs, and not before :data:`SETTLE` into them (a
  shorter hover gives none), per agent, the largest: what is left of a steady push
  (a steady wind) once the integral action has acted;
  ``offset_removed`` is ``hover_offset_m < OFFSET_TOLERANCE``.

:func:`compare_rows` puts the rows of several runs side by side.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Final

import numpy as np

from qf_core.vocabulary import Phase

from .data import RunData
from .formation_error import commanded, error_stats
from .legs import MIN_STEP, LegSpec, formation_legs

SETTLE: Final = 8.0
"""Time after a leg's start before its tracking counts as steady [s]: the 1 % settling
time of the default reference model (double pole at −0.8 1/s) after a speed step."""
MOVING: Final = (str(Phase.TRACK), str(Phase.SWEEP))
"""Phases in which the virtual leader moves."""
HOLD_WINDOW: Final = 5.0
"""Final part of a hover leg whose mean error is the steady offset [s]."""
OFFSET_TOLERANCE: Final = 0.1
"""Steady offset under which the integral action counts as having removed it [m]."""


def _feedforward(run: RunData, formation: int) -> bool | None:
    mission = run.mission
    if mission is None:
        return None
    for plan in getattr(mission, "formations", ()):
        if plan.id == formation:
            return bool(getattr(plan, "feedforward", True))
    return None


def formation_tracking(run: RunData, formation: int, steps: Sequence[dict[str, Any]],
                       effort: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The tracking row of ``formation`` (module docstring).

    :param steps: the run's ``step_response`` rows (:func:`~.metrics.run_metrics`).
    :param effort: the run's ``control_effort.per_agent`` rows.
    """
    legs, _ = formation_legs(run, formation)
    moving = [leg for leg in legs if leg.phase in MOVING]
    every, steady, offsets = [], [], []
    hovers = [leg for leg in legs if leg.phase == Phase.HOVER]
    for agent in run.agents_of(formation):
        s = run.quads[agent].status
        mission_time = np.asarray(run.mission_time(formation, s.t), dtype=float)
        keep = commanded(s.mode)
        for leg in hovers:
            window = (keep & (mission_time >= max(leg.start + SETTLE, leg.end - HOLD_WINDOW))
                      & (mission_time < leg.end))
            if np.any(window):
                offsets.append(float(np.linalg.norm(np.mean(s.formation_error[window],
                                                            axis=0))))
        for leg in moving:
            inside = keep & (mission_time >= leg.start) & (mission_time < leg.end)
            every.append(s.formation_error[inside])
            steady.append(s.formation_error[inside & (mission_time >= leg.start + SETTLE)
                                            & (mission_time < leg.end - leg.blend)])
    whole = error_stats(np.concatenate(every) if every else np.zeros((0, 3)))
    settled = error_stats(np.concatenate(steady) if steady else np.zeros((0, 3)))
    join = _join_overshoots(run, formation, legs[0]) if legs else []
    rows = [r for r in effort if r["formation"] == formation]
    track_effort = [sum(r["per_phase"].get(p, 0.0) for p in MOVING) for r in rows]
    return {"formation": formation, "scheme": run.scheme_of(formation),
            "feedforward": _feedforward(run, formation), "rms_m": whole.rms,
            "max_m": whole.max, "steady_rms_m": settled.rms, "samples": whole.samples,
            "steady_samples": settled.samples,
            "join_overshoot_pct": max(join) if join else None,
            "effort_track": float(np.mean(track_effort)) if track_effort else None,
            "hover_offset_m": max(offsets) if offsets else None,
            "offset_removed": (max(offsets) < OFFSET_TOLERANCE) if offsets else None,
            "settle_s": SETTLE}


def _join_overshoots(run: RunData, formation: int, leg: LegSpec) -> list[float]:
    """Overshoot [%] per agent and axis within the join leg (module docstring)."""
    out: list[float] = []
    for agent in run.agents_of(formation):
        q = run.quads[agent]
        s = q.status
        has = commanded(s.mode)
        if not np.any(has) or len(q.odom.t) == 0:
            continue
        first = float(s.t[has][0])
        status_time = np.asarray(run.mission_time(formation, s.t), dtype=float)
        in_join = has & (status_time < leg.end)
        if not np.any(in_join):
            continue
        slot = s.commanded[in_join][-1]
        odom_time = np.asarray(run.mission_time(formation, q.odom.t), dtype=float)
        window = (q.odom.t >= first) & (odom_time < leg.end)
        if not np.any(window):
            continue
        path = q.odom.position[window]
        for axis in range(3):
            step = slot[axis] - path[0, axis]
            if abs(step) >= MIN_STEP:
                beyond = np.max((path[:, axis] - slot[axis]) * np.sign(step))
                out.append(100.0 * max(float(beyond), 0.0) / abs(step))
    return out


def compare_rows(runs: Sequence[tuple[str, Sequence[dict[str, Any]]]]) -> list[list[Any]]:
    """Rows [run, formation, scheme, feedforward, rms, steady rms, max, overshoot, effort,
    hover offset] of several runs' ``tracking`` lists, formation by formation."""
    out: list[list[Any]] = []
    formations = sorted({row["formation"] for _, rows in runs for row in rows})
    for formation in formations:
        for name, rows in runs:
            for row in rows:
                if row["formation"] == formation:
                    out.append([name, formation, row["scheme"], row["feedforward"],
                                row["rms_m"], row["steady_rms_m"], row["max_m"],
                                row["join_overshoot_pct"], row["effort_track"],
                                row.get("hover_offset_m")])
    return out
