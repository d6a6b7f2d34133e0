#!/usr/bin/env python3
"""Analyse a recorded qf run: metrics, a Markdown report and the paper's figures.

    python tools/analyze_bag.py bags/RUN [--out DIR]

Writes into ``RUN/analysis/`` (or ``--out``): ``report.md`` (tables of metrics per
scheme and per formation, figures embedded by relative path), ``metrics.json``
(schema in ``qf_tools.metrics.run_metrics``) and PNG figures after the paper's
Section 4 (Figs. 8-14), plus ``fig_failover_timeline.png`` when the run had a
command-source change or a station takeover. A figure whose phase is absent from
the run is skipped and the report says so. Exit codes: 0 written, 2 bad input
(missing folder, not a bag, no qf topics).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from qf_bag.errors import BagError  # noqa: E402
from qf_tools.metrics import (  # noqa: E402
    AXES,
    UNCOMMANDED_MODES,
    PhaseSegment,
    RunData,
    formation_phases,
    load_run,
    run_metrics,
)

ANALYSIS_DIR = "analysis"
"""Default output folder, inside the bag folder."""
DPI = 110
"""Resolution of the PNG figures [dots per inch]."""
PLOT_MAX_POINTS = 4000
"""Most points drawn per line (longer series are decimated by a stride)."""
FIGSIZE = (10.0, 6.0)
"""Size of a single-panel figure [in]."""
FIGSIZE_TALL = (10.0, 8.0)
"""Size of a three-row figure [in]."""
SOURCE_COLOURS = {"none": "0.75", "relay": "tab:orange"}
"""Timeline colours of command sources (ground stations get one colour each)."""
LOG_RANGE = 1e-6
"""Decades shown below the peak on a logarithmic axis (as a ratio)."""
MIN_SPAN = 1.0
"""Least y-range of a position axis [m]."""
STATION_COLOURS = ("tab:blue", "tab:green", "tab:purple", "tab:brown")
"""Colours of the ground stations of formations 1, 2, ... (timeline)."""


# --------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class FigureSpec:
    """One figure: file name, what it shows, the phase it needs ('' for none) and its builder."""

    name: str
    title: str
    phase: str
    build: Callable[[RunData], Figure | str]


def _readable(ax: Any, min_span: float = MIN_SPAN) -> None:
    """Plain tick labels and a y-range of at least ``min_span`` [m], so noise is not blown up."""
    ax.ticklabel_format(axis="y", useOffset=False, style="plain")
    low, high = ax.get_ylim()
    if high - low < min_span:
        middle = 0.5 * (low + high)
        ax.set_ylim(middle - 0.5 * min_span, middle + 0.5 * min_span)


def _decimate(*arrays: np.ndarray) -> list[np.ndarray]:
    n = len(arrays[0]) if arrays else 0
    step = max(1, math.ceil(n / PLOT_MAX_POINTS))
    return [a[::step] for a in arrays]


def _segments(run: RunData, formation: int, phase: str) -> list[PhaseSegment]:
    return [s for s in formation_phases(run, formation) if s.phase == phase]


def _has_phase(run: RunData, phase: str) -> list[int]:
    return [f for f in run.formations if _segments(run, f, phase)]


def _label(run: RunData, agent: int) -> str:
    q = run.quads[agent]
    return f"quad{agent} (F{q.formation}, {q.scheme or 'unknown scheme'})"


def _representatives(run: RunData) -> list[int]:
    """One agent per formation: the lowest-numbered one with odometry."""
    out = []
    for formation in run.formations:
        agents = [a for a in run.agents_of(formation) if len(run.quads[a].odom.t)]
        if agents:
            out.append(agents[0])
    return out


def _mission_window(run: RunData, formation: int) -> tuple[float, float]:
    segments = formation_phases(run, formation)
    if not segments:
        return -math.inf, math.inf
    return segments[0].start, segments[-1].end


def _mask(t: np.ndarray, start: float, end: float) -> np.ndarray:
    return (t >= start) & (t <= end)


def _commanded(status: Any) -> np.ndarray:
    """Status samples that carry a commanded slot (a waiting agent reports none)."""
    return ~np.isin(status.mode, UNCOMMANDED_MODES)


def fig08_control_effort(run: RunData) -> Figure | str:
    agents = [a for a in _representatives(run) if len(run.quads[a].control.t)]
    if not agents:
        return "no control messages recorded"
    fig, ax = plt.subplots(figsize=FIGSIZE)
    for agent in agents:
        q = run.quads[agent]
        t = run.mission_time(q.formation, q.control.t)
        norm = q.control.norm
        keep = norm > 0
        t, norm = _decimate(t[keep], norm[keep])
        ax.semilogy(t, norm, label=_label(run, agent), linewidth=0.9)
    top = max(float(np.max(run.quads[a].control.norm)) for a in agents)
    if top > 0:
        ax.set_ylim(bottom=top * LOG_RANGE)
    ax.set_title("Fig. 8 - control effort of the two schemes, one agent per formation")
    ax.set_xlabel("mission time [s]")
    ax.set_ylabel("‖U‖ (u − mg [N], τ [rad/s²])")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return fig


def fig09_tracking(run: RunData) -> Figure | str:
    agents = [a for a in _representatives(run) if len(run.quads[a].status.t)]
    if not agents:
        return "no odometry and status recorded"
    fig, axes = plt.subplots(3, 1, figsize=FIGSIZE_TALL, sharex=True)
    for n, agent in enumerate(agents):
        q = run.quads[agent]
        colour = f"C{n}"
        start, end = _mission_window(run, q.formation)
        t_pos = run.mission_time(q.formation, q.odom.t)
        t_cmd = run.mission_time(q.formation, q.status.t)
        pos_mask, cmd_mask = _mask(t_pos, start, end), _mask(t_cmd, start, end) & _commanded(q.status)
        for a, ax in enumerate(axes):
            tp, yp = _decimate(t_pos[pos_mask], q.odom.position[pos_mask, a])
            ax.plot(tp, yp, color=colour, label=f"{_label(run, agent)} position")
            ax.plot(t_cmd[cmd_mask], q.status.commanded[cmd_mask, a], color=colour, linestyle="--",
                    label=f"quad{agent} commanded slot")
            if q.scheme == "model_following":
                ax.plot(t_cmd[cmd_mask], q.status.reference[cmd_mask, a], color=colour, linestyle=":",
                        label=f"quad{agent} reference model y_r")
    for a, ax in enumerate(axes):
        ax.set_ylabel(f"{AXES[a]} [m]")
        ax.grid(True, alpha=0.3)
        _readable(ax)
    axes[0].legend(fontsize="small", ncol=2)
    axes[-1].set_xlabel("mission time [s]")
    fig.suptitle("Fig. 9 - tracking performance: position vs commanded slot")
    return fig


def fig10_joining(run: RunData) -> Figure | str:
    formations = _has_phase(run, "join")
    if not formations:
        return "the run has no join phase"
    fig, axes = plt.subplots(1, len(formations), figsize=(6.0 * len(formations), 6.0), squeeze=False)
    for ax, formation in zip(axes[0], formations):
        seg = _segments(run, formation, "join")[0]
        for n, agent in enumerate(run.agents_of(formation)):
            q = run.quads[agent]
            t = run.mission_time(formation, q.odom.t)
            m = _mask(t, seg.start, seg.end)
            if not np.any(m):
                continue
            x, y = _decimate(q.odom.position[m, 0], q.odom.position[m, 1])
            ax.plot(x, y, color=f"C{n}", label=f"quad{agent}")
            ax.plot(x[0], y[0], "o", color=f"C{n}", markersize=7)
            ts = run.mission_time(formation, q.status.t)
            before = np.nonzero((ts <= seg.end) & _commanded(q.status))[0]
            if len(before):
                slot = q.status.commanded[before[-1]]
                ax.plot(slot[0], slot[1], "*", color=f"C{n}", markersize=14, markeredgecolor="k")
        ax.plot([], [], "ko", label="start")
        ax.plot([], [], "k*", label="commanded slot")
        ax.set_title(f"formation {formation} ({run.scheme_of(formation)}), join {seg.start:.0f}-{seg.end:.0f} s")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    fig.suptitle("Fig. 10 - quadcopters joining to make the formation geometry (X-Y)")
    return fig


def fig11_trajectories_3d(run: RunData) -> Figure | str:
    if not _has_phase(run, "track"):
        return "the run has no track phase"
    fig = plt.figure(figsize=FIGSIZE_TALL)
    ax = fig.add_subplot(projection="3d")
    n = 0
    for formation in run.formations:
        start, end = _mission_window(run, formation)
        for agent in run.agents_of(formation):
            q = run.quads[agent]
            t = run.mission_time(formation, q.odom.t)
            m = _mask(t, start, end)
            if not np.any(m):
                continue
            x, y, z = _decimate(*q.odom.position[m].T)
            ax.plot(x, y, z, color=f"C{n}", label=f"quad{agent} (F{formation})")
            ax.scatter([x[0]], [y[0]], [z[0]], color=f"C{n}", marker="o")
            ax.scatter([x[-1]], [y[-1]], [z[-1]], color=f"C{n}", marker="s")
            n += 1
        leader = run.leaders.get(formation)
        if leader is not None and len(leader.t):
            t = run.mission_time(formation, leader.t)
            m = _mask(t, start, end)
            if np.any(m):
                x, y, z = _decimate(*leader.position[m].T)
                ax.plot(x, y, z, color="k", linestyle="--", linewidth=1.2, label=f"VL {formation}")
                ax.scatter([x[0]], [y[0]], [z[0]], color="k", marker="o")
                ax.scatter([x[-1]], [y[-1]], [z[-1]], color="k", marker="s")
    ax.scatter([], [], color="0.4", marker="o", label="start")
    ax.scatter([], [], color="0.4", marker="s", label="end")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title("Fig. 11 - trajectory tracking by the formations, with virtual leaders")
    ax.legend(fontsize="small", loc="upper left")
    return fig


def fig12_sweep(run: RunData) -> Figure | str:
    formations = _has_phase(run, "sweep")
    if not formations:
        return "the run has no sweep phase"
    fig, axes = plt.subplots(len(formations), 1, figsize=FIGSIZE, squeeze=False)
    for ax, formation in zip(axes[:, 0], formations):
        for seg in _segments(run, formation, "sweep"):
            for n, agent in enumerate(run.agents_of(formation)):
                q = run.quads[agent]
                t = run.mission_time(formation, q.odom.t)
                m = _mask(t, seg.start, seg.end)
                if np.any(m):
                    x, y = _decimate(q.odom.position[m, 0], q.odom.position[m, 1])
                    ax.plot(x, y, color=f"C{n}", label=f"quad{agent} position")
                ts = run.mission_time(formation, q.status.t)
                ms = _mask(ts, seg.start, seg.end) & _commanded(q.status)
                if np.any(ms):
                    ax.plot(q.status.commanded[ms, 0], q.status.commanded[ms, 1], color=f"C{n}",
                            linestyle="--", linewidth=0.9, label=f"quad{agent} commanded slot")
            leader = run.leaders.get(formation)
            if leader is not None and len(leader.t):
                ml = _mask(run.mission_time(formation, leader.t), seg.start, seg.end)
                ax.plot(leader.position[ml, 0], leader.position[ml, 1], "k:", label=f"VL {formation}")
        ax.set_title(f"formation {formation} ({run.scheme_of(formation)})")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="x-small", ncol=2)
    fig.suptitle("Fig. 12 - sinusoidal sweep (X-Y)")
    return fig


def fig13_hover(run: RunData) -> Figure | str:
    formations = _has_phase(run, "hover")
    if not formations:
        return "the run has no hover phase"
    fig, axes = plt.subplots(3, len(formations), figsize=(6.0 * len(formations), 8.0), squeeze=False, sharex="col")
    for col, formation in enumerate(formations):
        seg = _segments(run, formation, "hover")[0]
        for n, agent in enumerate(run.agents_of(formation)):
            q = run.quads[agent]
            t = run.mission_time(formation, q.odom.t)
            m = _mask(t, seg.start, seg.end)
            ts = run.mission_time(formation, q.status.t)
            ms = _mask(ts, seg.start, seg.end) & _commanded(q.status)
            for a in range(3):
                ax = axes[a, col]
                if np.any(m):
                    tt, yy = _decimate(t[m], q.odom.position[m, a])
                    ax.plot(tt, yy, color=f"C{n}", label=f"quad{agent}")
                if np.any(ms):
                    ax.plot(ts[ms], q.status.commanded[ms, a], color=f"C{n}", linestyle="--", linewidth=0.8)
        for a in range(3):
            axes[a, col].set_ylabel(f"{AXES[a]} [m]")
            axes[a, col].grid(True, alpha=0.3)
            _readable(axes[a, col])
        axes[0, col].set_title(f"formation {formation} ({run.scheme_of(formation)}), "
                               f"hover {seg.start:.0f}-{seg.end:.0f} s (dashed: slots)")
        axes[0, col].legend(fontsize="small", ncol=2)
        axes[-1, col].set_xlabel("mission time [s]")
    fig.suptitle("Fig. 13 - positions during hover")
    return fig


def fig14_same_trajectory(run: RunData) -> Figure | str:
    if not _has_phase(run, "track"):
        return "the run has no track phase"
    fig, ax = plt.subplots(figsize=FIGSIZE)
    styles = ("-", "--", "-.", ":")
    n = 0
    for k, formation in enumerate(run.formations):
        start, end = _mission_window(run, formation)
        for agent in run.agents_of(formation):
            q = run.quads[agent]
            t = run.mission_time(formation, q.odom.t)
            m = _mask(t, start, end)
            if not np.any(m):
                continue
            tt, yy = _decimate(t[m], q.odom.position[m, 1])
            ax.plot(tt, yy, color=f"C{n}", linestyle=styles[k % len(styles)],
                    label=f"quad{agent} (F{formation}, {q.scheme})")
            n += 1
    ax.set_title("Fig. 14 - Y position of all agents of both formations")
    ax.set_xlabel("mission time [s]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    _readable(ax)
    ax.legend(fontsize="small", ncol=2)
    return fig


def _source_colour(source: str, station: str) -> str:
    if source.startswith("relay"):
        return SOURCE_COLOURS["relay"]
    if source == "ground_station":
        digits = "".join(ch for ch in station.split("/")[0] if ch.isdigit())
        return STATION_COLOURS[(int(digits) - 1) % len(STATION_COLOURS)] if digits else "tab:blue"
    return SOURCE_COLOURS["none"]


def _runs(values: Sequence[Any]) -> list[tuple[int, int]]:
    """[start, end) index runs of equal consecutive values."""
    out = []
    start = 0
    for k in range(1, len(values) + 1):
        if k == len(values) or values[k] != values[start]:
            out.append((start, k))
            start = k
    return out


def fig_failover_timeline(run: RunData) -> Figure | str:
    reference = run.formations[0] if run.formations else 0
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(12.0, 8.0), sharex=True,
                                      gridspec_kw={"height_ratios": [max(1, len(run.quads)), max(1, len(run.stations))]})
    labels: dict[str, str] = {}
    for row, q in enumerate(q for _, q in sorted(run.quads.items())):
        s = q.status
        if not len(s.t):
            continue
        t = run.mission_time(reference, s.t)
        keys = [f"{src}|{st}" for src, st in zip(s.source, s.station)]
        for a, b in _runs(keys):
            end = t[b] if b < len(t) else t[-1]
            source, station = keys[a].split("|", 1)
            colour = _source_colour(source, station)
            top.broken_barh([(t[a], end - t[a])], (row - 0.4, 0.8), color=colour)
            name = source if source != "ground_station" else f"ground_station ({station})"
            labels.setdefault(name, colour)
    top.set_yticks(range(len(run.quads)), [f"quad{a}" for a in sorted(run.quads)])
    top.set_ylabel("command source")
    top.legend(handles=[plt.Rectangle((0, 0), 1, 1, color=c) for c in labels.values()],
               labels=list(labels), fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    for row, st in enumerate(st for _, st in sorted(run.stations.items())):
        t = run.mission_time(reference, st.t)
        for f_row, covered in enumerate(sorted({c for cov in st.covering for c in cov})):
            has = [covered in cov for cov in st.covering]
            for a, b in _runs(has):
                if not has[a]:
                    continue
                end = t[b] if b < len(t) else t[-1]
                height = 0.8 / max(1, len({c for cov in st.covering for c in cov}))
                bottom.broken_barh([(t[a], end - t[a])], (row - 0.4 + f_row * height, height),
                                   color=STATION_COLOURS[(covered - 1) % len(STATION_COLOURS)])
        # silence: where consecutive heartbeats are far apart, the station was not heard
        gaps = np.nonzero(np.diff(t) > 1.0)[0]
        for k in gaps:
            bottom.axvspan(t[k], t[k + 1], ymin=0, ymax=1, color="red", alpha=0.08)
    bottom.set_yticks(range(len(run.stations)), [f"station {f}" for f in sorted(run.stations)])
    bottom.set_ylabel("covering (colour: formation)")
    bottom.legend(handles=[plt.Rectangle((0, 0), 1, 1, color=STATION_COLOURS[(f - 1) % len(STATION_COLOURS)])
                           for f in run.formations] + [plt.Rectangle((0, 0), 1, 1, color="red", alpha=0.2)],
                  labels=[f"formation {f}" for f in run.formations] + ["no heartbeat"], fontsize="small",
                  loc="upper left", bbox_to_anchor=(1.01, 1.0))
    bottom.set_xlabel(f"mission time [s] (formation {reference} clock)")
    fig.suptitle("Failover timeline: command source per agent, station covering")
    return fig


FIGURES = (
    FigureSpec("fig08_control_effort.png", "Fig. 8: control effort of the two schemes", "", fig08_control_effort),
    FigureSpec("fig09_tracking.png", "Fig. 9: tracking of one agent per scheme", "", fig09_tracking),
    FigureSpec("fig10_joining.png", "Fig. 10: joining (X-Y)", "join", fig10_joining),
    FigureSpec("fig11_trajectories_3d.png", "Fig. 11: 3-D trajectories", "track", fig11_trajectories_3d),
    FigureSpec("fig12_sweep.png", "Fig. 12: sinusoidal sweep (X-Y)", "sweep", fig12_sweep),
    FigureSpec("fig13_hover.png", "Fig. 13: hover", "hover", fig13_hover),
    FigureSpec("fig14_same_trajectory.png", "Fig. 14: Y of all agents", "track", fig14_same_trajectory),
)
FAILOVER_FIGURE = FigureSpec("fig_failover_timeline.png", "Failover timeline", "", fig_failover_timeline)


def write_figures(run: RunData, out: Path, failover: bool) -> tuple[list[tuple[FigureSpec, Path]], list[tuple[FigureSpec, str]]]:
    """Build and save every figure; return (written, skipped with the reason)."""
    specs = list(FIGURES) + ([FAILOVER_FIGURE] if failover else [])
    written, skipped = [], []
    for spec in specs:
        result = spec.build(run)
        if isinstance(result, str):
            skipped.append((spec, result))
            continue
        path = out / spec.name
        result.tight_layout()
        result.savefig(path, dpi=DPI)
        plt.close(result)
        written.append((spec, path))
    if not failover:
        skipped.append((FAILOVER_FIGURE, "no command-source change or station takeover in the run"))
    return written, skipped


# --------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------

def _f(value: Any, fmt: str = ".2f") -> str:
    return "-" if value is None else format(value, fmt)


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines + [""]


def render_report(metrics: dict[str, Any], written: Sequence[tuple[FigureSpec, Path]],
                  skipped: Sequence[tuple[FigureSpec, str]], out: Path) -> str:
    """The Markdown report (figures linked relative to ``out``)."""
    lines = [f"# Analysis of `{Path(metrics['bag']).name}`", ""]
    lines += [f"- bag: `{metrics['bag']}`",
              f"- mission: {metrics['mission'] or 'unknown'}"
              + (f" ({metrics['mission_note']})" if metrics["mission_note"] else ""),
              f"- recorded: {_f(metrics['duration_s'], '.1f')} s"]
    for f, info in metrics["formations"].items():
        lines.append(f"- formation {f}: {info['scheme'] or 'unknown scheme'}, agents "
                     f"{', '.join(f'quad{a}' for a in info['agents'])}; mission time 0 at bag time "
                     f"{_f(info['mission_clock_offset_s'], '.3f')} s; legs from the {info['legs_from']}")
    lines += ["", "Times: bag time [s since the first message]; mission time [s] of each formation.", ""]

    lines += ["## Data", ""]
    lines += _table(["topic", "type", "messages", "rate [Hz]", "largest gap [s]"],
                    [[f"`{t}`", i["type"].split("/")[-1], str(i["count"]), _f(i["rate_hz"], ".1f"),
                      _f(i["max_gap_s"], ".3f")] for t, i in metrics["topics"].items()])

    lines += ["## Step response per leg", "",
              "Relative to the command change at each leg boundary (join: from the measured start position). "
              "Rise 10-90 %, overshoot in % of the change, settling into a 2 % band; track legs are ramps, so "
              "their rise time includes the ramp. '-' = not reached within the window.", ""]
    schemes = sorted({r["scheme"] for r in metrics["step_response"]})
    for scheme in schemes:
        rows = [r for r in metrics["step_response"] if r["scheme"] == scheme]
        lines += [f"### Scheme `{scheme}`", ""]
        lines += _table(["agent", "leg", "phase", "axis", "command [m]", "rise [s]", "overshoot [%]", "settling [s]",
                         "final error [m]"],
                        [[f"quad{r['agent']}", str(r["leg"]), r["phase"], r["axis"],
                          f"{_f(r['y_initial'])} -> {_f(r['y_final'])}", _f(r["rise_time_s"]),
                          _f(r["overshoot_pct"], ".1f"), _f(r["settling_time_s"]), _f(r["final_error_m"], ".3f")]
                         for r in rows])
    if not schemes:
        lines += ["No leg changed a command by the minimum step.", ""]

    lines += ["## Formation error per phase", "", "‖position − commanded slot‖ from the agents' status "
              "(samples without a command left out).", ""]
    for f in metrics["formations"]:
        rows = [r for r in metrics["formation_error"]["per_agent"] if str(r["formation"]) == f]
        total = [r for r in metrics["formation_error"]["per_formation"] if str(r["formation"]) == f]
        lines += [f"### Formation {f} ({metrics['formations'][f]['scheme'] or 'unknown scheme'})", ""]
        if not rows:
            lines += ["No agent status with a command recorded.", ""]
            continue
        lines += _table(["agent", "phase", "RMS [m]", "max [m]", "samples"],
                        [[f"quad{r['agent']}", r["phase"], _f(r["rms_m"], ".3f"), _f(r["max_m"], ".3f"),
                          str(r["samples"])] for r in rows]
                        + [["**all**", r["phase"], _f(r["rms_m"], ".3f"), _f(r["max_m"], ".3f"), str(r["samples"])]
                           for r in total])

    lines += ["## Control effort per scheme", "",
              "∫‖U‖² dt (trapezoid on the control messages' receive times) and peak ‖U‖; "
              "U mixes N and rad/s².", ""]
    if not any(r["samples"] for r in metrics["control_effort"]["per_agent"]):
        lines += ["No control messages recorded.", ""]
    for scheme, entry in metrics["control_effort"]["per_scheme"].items():
        rows = [r for r in metrics["control_effort"]["per_agent"] if (r["scheme"] or "unknown") == scheme]
        phases = list(dict.fromkeys(p for r in rows for p in r["per_phase"]))
        lines += [f"### Scheme `{scheme}`", ""]
        lines += _table(["agent", "∫‖U‖² dt", "peak ‖U‖", "messages", "span [s]"] + [f"in {p}" for p in phases],
                        [[f"quad{r['agent']}", _f(r["integral_u2"], ".3g"), _f(r["peak_u"], ".3g"), str(r["samples"]),
                          _f(r["duration_s"], ".1f")] + [_f(r["per_phase"].get(p), ".3g") for p in phases]
                         for r in rows]
                        + [["**mean per agent**", _f(entry["integral_u2_mean"], ".3g"), _f(entry["peak_u"], ".3g"),
                            "", ""] + ["" for _ in phases]])

    lines += ["## Separation", ""]
    md = metrics["min_distance"]
    if md["agents"]:
        lines.append(f"- minimum inter-agent distance: {_f(md['distance_m'])} m, quad{md['agents'][0]} and "
                     f"quad{md['agents'][1]}, at mission time {_f(md['mission_time'], '.1f')} s "
                     "(positions time-aligned on a 0.05 s grid)")
        fl = md["in_flight"]
        if fl["agents"]:
            lines.append(f"- in flight (both above {_f(fl['min_altitude_m'], '.1f')} m): {_f(fl['distance_m'])} m, "
                         f"quad{fl['agents'][0]} and quad{fl['agents'][1]}, at mission time "
                         f"{_f(fl['mission_time'], '.1f')} s")
    else:
        lines.append("- minimum inter-agent distance: fewer than two agents with odometry")
    alt = metrics["altitude_separation"]
    if alt:
        lines.append(f"- altitude separation of the virtual leaders of formations {alt['formations'][0]} and "
                     f"{alt['formations'][1]}: minimum {_f(alt['min_abs_m'])} m at mission time "
                     f"{_f(alt['mission_time'], '.1f')} s, mean {_f(alt['mean_abs_m'])} m")
        over = alt["while_overlapping"]
        required = f" (required: {_f(alt['required_m'], '.1f')} m)" if alt["required_m"] is not None else ""
        if over:
            lines.append(f"- while their footprints overlap ({_f(over['seconds'], '.1f')} s, margin "
                         f"{_f(over['footprint_margin_m'], '.1f')} m): minimum {_f(over['min_abs_m'])} m at mission "
                         f"time {_f(over['mission_time'], '.1f')} s{required}")
        else:
            lines.append("- the formations' footprints never overlap (measured positions)")
    else:
        lines.append("- altitude separation: needs two formations with virtual leaders")
    lines.append("")

    lines += ["## Failover", ""]
    fo = metrics["failover"]
    lines += _table(["agent", "mission time [s]", "from", "to", "kind", "since last command [s]", "uplink silent [s]"],
                    [[f"quad{s['agent']}", _f(s["mission_time"], ".2f"),
                      f"{s['from_source']} {s['from_station']}".strip(), f"{s['to_source']} {s['to_station']}".strip(),
                      s["kind"], _f(s["delay_s"], ".2f"), _f(s["uplink_silence_s"], ".2f")]
                     for s in fo["source_switches"]]) if fo["source_switches"] else ["No command-source change.", ""]
    lines += _table(["station", "mission time [s]", "change", "formations", "covering", "peer silent [s]", "note"],
                    [[f"station {c['formation']}", _f(c["mission_time"], ".2f"), c["kind"],
                      ", ".join(map(str, c["formations"])), f"{c['before']} -> {c['after']}",
                      _f(c["peer_silence_s"], ".2f"), c["note"]] for c in fo["station_changes"]]) \
        if fo["station_changes"] else ["No station heartbeats.", ""]

    lines += ["## Figures", ""]
    for spec, path in written:
        lines += [f"### {spec.title}", "", f"![{spec.title}]({path.relative_to(out).as_posix()})", ""]
    if skipped:
        lines += ["Skipped:", ""]
        lines += [f"- `{spec.name}` ({spec.title}): {reason}" for spec, reason in skipped]
        lines.append("")
    return "\n".join(lines)


# --------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------

class InputError(Exception):
    """The input is not an analysable qf bag."""


def analyze(bag: Path, out: Path) -> tuple[dict[str, Any], list[Path]]:
    """Analyse ``bag`` into ``out``; return the metrics and the files written.

    :raises InputError: when ``bag`` is not a folder, not a bag, or has no qf topics.
    """
    if not bag.exists():
        raise InputError(f"{bag}: no such folder")
    if not bag.is_dir():
        raise InputError(f"{bag}: expected a bag folder (with metadata.yaml), found a file")
    if not (bag / "metadata.yaml").is_file():
        raise InputError(f"{bag}: not a rosbag2 bag (no metadata.yaml)")
    try:
        run = load_run(bag)
    except BagError as error:
        raise InputError(str(error)) from error
    if not run.quads and not run.stations:
        raise InputError(f"{bag}: no qf topics (/formation*/quad*/..., /formation*/ground_station/status) in the bag; "
                         f"found {', '.join(sorted(run.topic_counts)) or 'none'}")
    out.mkdir(parents=True, exist_ok=True)
    metrics = run_metrics(run)
    written, skipped = write_figures(run, out, bool(metrics["failover"]["any"]))
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    (out / "report.md").write_text(render_report(metrics, written, skipped, out))
    return metrics, [out / "report.md", out / "metrics.json"] + [p for _, p in written]


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("bag", type=Path, help="bag folder of a run (bags/<UTC>_<mission>)")
    parser.add_argument("--out", type=Path, help=f"output folder (default: BAG/{ANALYSIS_DIR})")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    out = args.out if args.out is not None else args.bag / ANALYSIS_DIR
    started = time.monotonic()
    try:
        _, files = analyze(args.bag, out)
    except InputError as error:
        print(f"analyze_bag: {error}", file=sys.stderr)
        return 2
    print(f"analyze_bag: wrote {len(files)} files to {out} in {time.monotonic() - started:.1f} s")
    for path in files:
        print(f"  {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
