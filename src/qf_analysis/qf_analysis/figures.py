"""The paper's figures (Section 4, Figs. 8-14) and the failover timeline, from a run.

Each figure is built by a function ``RunData -> Figure | str``: the figure, or
why it cannot be drawn (its phase is absent from the run). Figures are
``matplotlib.figure.Figure`` objects drawn by the Agg canvas, without pyplot, so
the analysis sets no global backend. Long series are decimated by a stride to
at most :data:`PLOT_MAX_POINTS` points per line. Times on the axes are mission
times [s]; positions are in metres in the ``world`` frame.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from qf_core.vocabulary import CommandSource, Phase, Scheme, relayer_of

from .data import AXES, RunData
from .formation_error import commanded
from .legs import PhaseSegment, formation_phases

DPI = 110
"""Resolution of the PNG figures [dots per inch]."""
PLOT_MAX_POINTS = 4000
"""Most points drawn per line (longer series are decimated by a stride)."""
FIGSIZE = (10.0, 6.0)
"""Size of a single-panel figure [in]."""
FIGSIZE_TALL = (10.0, 8.0)
"""Size of a three-row figure [in]."""
SOURCE_COLOURS = {CommandSource.NONE: "0.75", "relay": "tab:orange"}
"""Timeline colours of command sources (ground stations get one colour each)."""
LOG_RANGE = 1e-6
"""Decades shown below the peak on a logarithmic axis (as a ratio)."""
MIN_SPAN = 1.0
"""Least y-range of a position axis [m]."""
STATION_COLOURS = ("tab:blue", "tab:green", "tab:purple", "tab:brown")
"""Colours of the ground stations of formations 1, 2, ... (timeline)."""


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


def _track(run: RunData, formation: int, agent: int, start: float,
           end: float) -> tuple[np.ndarray, np.ndarray]:
    """Odometry of ``agent`` at mission times [start, end] of ``formation``.

    :return: (mission time [s], (N,); position [m; world], (N, 3)).
    """
    odom = run.quads[agent].odom
    t = run.mission_time(formation, odom.t)
    m = _mask(t, start, end)
    return t[m], odom.position[m]


def _slots(run: RunData, formation: int, agent: int, start: float,
           end: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Commanded slots of ``agent`` at mission times [start, end] (statuses with a command).

    :return: (mission time [s], (K,); slot [m; world], (K, 3); reference y_r [m; world], (K, 3)).
    """
    status = run.quads[agent].status
    t = run.mission_time(formation, status.t)
    m = _mask(t, start, end) & commanded(status.mode)
    return t[m], status.commanded[m], status.reference[m]


def _xy_axes(ax: Any, title: str, **legend: Any) -> None:
    """Title, metre labels, equal scales and a legend of an X-Y plot."""
    ax.set_title(title)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(**legend)


def fig08_control_effort(run: RunData) -> Figure | str:
    """Fig. 8: ``||U||`` over mission time (log scale), one agent per formation."""
    agents = [a for a in _representatives(run) if len(run.quads[a].control.t)]
    if not agents:
        return "no control messages recorded"
    fig = Figure(figsize=FIGSIZE)
    ax = fig.subplots()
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
    """Fig. 9: x, y, z of one agent per formation against its commanded slot (and y_r)."""
    agents = [a for a in _representatives(run) if len(run.quads[a].status.t)]
    if not agents:
        return "no odometry and status recorded"
    fig = Figure(figsize=FIGSIZE_TALL)
    axes = fig.subplots(3, 1, sharex=True)
    for n, agent in enumerate(agents):
        q = run.quads[agent]
        colour = f"C{n}"
        start, end = _mission_window(run, q.formation)
        t_pos, position = _track(run, q.formation, agent, start, end)
        t_cmd, slot, reference = _slots(run, q.formation, agent, start, end)
        for a, ax in enumerate(axes):
            tp, yp = _decimate(t_pos, position[:, a])
            ax.plot(tp, yp, color=colour, label=f"{_label(run, agent)} position")
            ax.plot(t_cmd, slot[:, a], color=colour, linestyle="--",
                    label=f"quad{agent} commanded slot")
            if q.scheme == Scheme.MODEL_FOLLOWING:
                ax.plot(t_cmd, reference[:, a], color=colour, linestyle=":",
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
    """Fig. 10: X-Y paths during the join, from the start to the commanded slot."""
    formations = _has_phase(run, Phase.JOIN)
    if not formations:
        return "the run has no join phase"
    fig = Figure(figsize=(6.0 * len(formations), 6.0))
    axes = fig.subplots(1, len(formations), squeeze=False)
    for ax, formation in zip(axes[0], formations):
        seg = _segments(run, formation, Phase.JOIN)[0]
        for n, agent in enumerate(run.agents_of(formation)):
            t, position = _track(run, formation, agent, seg.start, seg.end)
            if not len(t):
                continue
            x, y = _decimate(position[:, 0], position[:, 1])
            ax.plot(x, y, color=f"C{n}", label=f"quad{agent}")
            ax.plot(x[0], y[0], "o", color=f"C{n}", markersize=7)
            status = run.quads[agent].status
            ts = run.mission_time(formation, status.t)
            before = np.nonzero((ts <= seg.end) & commanded(status.mode))[0]
            if len(before):
                slot = status.commanded[before[-1]]
                ax.plot(slot[0], slot[1], "*", color=f"C{n}", markersize=14, markeredgecolor="k")
        ax.plot([], [], "ko", label="start")
        ax.plot([], [], "k*", label="commanded slot")
        _xy_axes(ax, f"formation {formation} ({run.scheme_of(formation)}), "
                 f"join {seg.start:.0f}-{seg.end:.0f} s", fontsize="small")
    fig.suptitle("Fig. 10 - quadcopters joining to make the formation geometry (X-Y)")
    return fig


def fig11_trajectories_3d(run: RunData) -> Figure | str:
    """Fig. 11: 3-D trajectories of every agent and the virtual leaders."""
    if not _has_phase(run, Phase.TRACK):
        return "the run has no track phase"
    fig = Figure(figsize=FIGSIZE_TALL)
    ax = fig.add_subplot(projection="3d")
    n = 0
    for formation in run.formations:
        start, end = _mission_window(run, formation)
        for agent in run.agents_of(formation):
            t, position = _track(run, formation, agent, start, end)
            if not len(t):
                continue
            x, y, z = _decimate(*position.T)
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
    """Fig. 12: X-Y of the sweep, positions against slots and the virtual leader."""
    formations = _has_phase(run, Phase.SWEEP)
    if not formations:
        return "the run has no sweep phase"
    fig = Figure(figsize=FIGSIZE)
    axes = fig.subplots(len(formations), 1, squeeze=False)
    for ax, formation in zip(axes[:, 0], formations):
        for seg in _segments(run, formation, Phase.SWEEP):
            for n, agent in enumerate(run.agents_of(formation)):
                t, position = _track(run, formation, agent, seg.start, seg.end)
                if len(t):
                    x, y = _decimate(position[:, 0], position[:, 1])
                    ax.plot(x, y, color=f"C{n}", label=f"quad{agent} position")
                ts, slot, _ = _slots(run, formation, agent, seg.start, seg.end)
                if len(ts):
                    ax.plot(slot[:, 0], slot[:, 1], color=f"C{n}", linestyle="--",
                            linewidth=0.9, label=f"quad{agent} commanded slot")
            leader = run.leaders.get(formation)
            if leader is not None and len(leader.t):
                ml = _mask(run.mission_time(formation, leader.t), seg.start, seg.end)
                ax.plot(leader.position[ml, 0], leader.position[ml, 1], "k:",
                        label=f"VL {formation}")
        _xy_axes(ax, f"formation {formation} ({run.scheme_of(formation)})", fontsize="x-small",
                 ncol=2)
    fig.suptitle("Fig. 12 - sinusoidal sweep (X-Y)")
    return fig


def fig13_hover(run: RunData) -> Figure | str:
    """Fig. 13: x, y, z of every agent during the hover, against its slot."""
    formations = _has_phase(run, Phase.HOVER)
    if not formations:
        return "the run has no hover phase"
    fig = Figure(figsize=(6.0 * len(formations), 8.0))
    axes = fig.subplots(3, len(formations), squeeze=False, sharex="col")
    for col, formation in enumerate(formations):
        seg = _segments(run, formation, Phase.HOVER)[0]
        for n, agent in enumerate(run.agents_of(formation)):
            t, position = _track(run, formation, agent, seg.start, seg.end)
            ts, slot, _ = _slots(run, formation, agent, seg.start, seg.end)
            for a in range(3):
                ax = axes[a, col]
                if len(t):
                    tt, yy = _decimate(t, position[:, a])
                    ax.plot(tt, yy, color=f"C{n}", label=f"quad{agent}")
                if len(ts):
                    ax.plot(ts, slot[:, a], color=f"C{n}", linestyle="--", linewidth=0.8)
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
    """Fig. 14: Y of every agent of both formations over mission time."""
    if not _has_phase(run, Phase.TRACK):
        return "the run has no track phase"
    fig = Figure(figsize=FIGSIZE)
    ax = fig.subplots()
    styles = ("-", "--", "-.", ":")
    n = 0
    for k, formation in enumerate(run.formations):
        start, end = _mission_window(run, formation)
        for agent in run.agents_of(formation):
            t, position = _track(run, formation, agent, start, end)
            if not len(t):
                continue
            tt, yy = _decimate(t, position[:, 1])
            ax.plot(tt, yy, color=f"C{n}", linestyle=styles[k % len(styles)],
                    label=f"quad{agent} (F{formation}, {run.quads[agent].scheme})")
            n += 1
    ax.set_title("Fig. 14 - Y position of all agents of both formations")
    ax.set_xlabel("mission time [s]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    _readable(ax)
    ax.legend(fontsize="small", ncol=2)
    return fig


def _formation_colour(formation: int) -> str:
    """Colour of formation ``formation`` (1, 2, ...) and of its ground station."""
    return STATION_COLOURS[(formation - 1) % len(STATION_COLOURS)]


def _source_colour(source: str, station: str) -> str:
    if relayer_of(source) is not None:
        return SOURCE_COLOURS["relay"]
    if source == CommandSource.GROUND_STATION:
        digits = "".join(ch for ch in station.split("/")[0] if ch.isdigit())
        return _formation_colour(int(digits)) if digits else STATION_COLOURS[0]
    return SOURCE_COLOURS[CommandSource.NONE]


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
    """Command source of every agent and covering of every station over mission time."""
    reference = run.formations[0] if run.formations else 0
    fig = Figure(figsize=(12.0, 8.0))
    top, bottom = fig.subplots(2, 1, sharex=True, gridspec_kw={
        "height_ratios": [max(1, len(run.quads)), max(1, len(run.stations))]})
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
            name = source if source != CommandSource.GROUND_STATION else f"{source} ({station})"
            labels.setdefault(name, colour)
    top.set_yticks(range(len(run.quads)), [f"quad{a}" for a in sorted(run.quads)])
    top.set_ylabel("command source")
    top.legend(handles=[Rectangle((0, 0), 1, 1, color=c) for c in labels.values()],
               labels=list(labels), fontsize="small", loc="upper left",
               bbox_to_anchor=(1.01, 1.0))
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
                                   color=_formation_colour(covered))
        # silence: where consecutive heartbeats are far apart, the station was not heard
        gaps = np.nonzero(np.diff(t) > 1.0)[0]
        for k in gaps:
            bottom.axvspan(t[k], t[k + 1], ymin=0, ymax=1, color="red", alpha=0.08)
    bottom.set_yticks(range(len(run.stations)), [f"station {f}" for f in sorted(run.stations)])
    bottom.set_ylabel("covering (colour: formation)")
    bottom.legend(handles=[Rectangle((0, 0), 1, 1, color=_formation_colour(f))
                           for f in run.formations]
                  + [Rectangle((0, 0), 1, 1, color="red", alpha=0.2)],
                  labels=[f"formation {f}" for f in run.formations] + ["no heartbeat"],
                  fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    bottom.set_xlabel(f"mission time [s] (formation {reference} clock)")
    fig.suptitle("Failover timeline: command source per agent, station covering")
    return fig


FIGURES = (
    FigureSpec("fig08_control_effort.png", "Fig. 8: control effort of the two schemes", "",
               fig08_control_effort),
    FigureSpec("fig09_tracking.png", "Fig. 9: tracking of one agent per scheme", "",
               fig09_tracking),
    FigureSpec("fig10_joining.png", "Fig. 10: joining (X-Y)", Phase.JOIN, fig10_joining),
    FigureSpec("fig11_trajectories_3d.png", "Fig. 11: 3-D trajectories", Phase.TRACK,
               fig11_trajectories_3d),
    FigureSpec("fig12_sweep.png", "Fig. 12: sinusoidal sweep (X-Y)", Phase.SWEEP, fig12_sweep),
    FigureSpec("fig13_hover.png", "Fig. 13: hover", Phase.HOVER, fig13_hover),
    FigureSpec("fig14_same_trajectory.png", "Fig. 14: Y of all agents", Phase.TRACK,
               fig14_same_trajectory),
)
"""The paper's figures, in the order of the report."""
FAILOVER_FIGURE = FigureSpec("fig_failover_timeline.png", "Failover timeline", "",
                             fig_failover_timeline)
"""Drawn when the run had a command-source change or a station takeover."""

Written = list[tuple[FigureSpec, Path]]
"""Figures saved, with their paths."""
Skipped = list[tuple[FigureSpec, str]]
"""Figures not drawn, with the reason."""


def write_figures(run: RunData, out: Path, failover: bool) -> tuple[Written, Skipped]:
    """Build and save every figure into ``out``; return (written, skipped with the reason).

    :param run: the run.
    :param out: existing output folder.
    :param failover: whether to draw the failover timeline.
    """
    specs = list(FIGURES) + ([FAILOVER_FIGURE] if failover else [])
    written: Written = []
    skipped: Skipped = []
    for spec in specs:
        result = spec.build(run)
        if isinstance(result, str):
            skipped.append((spec, result))
            continue
        path = out / spec.name
        result.tight_layout()
        result.savefig(path, dpi=DPI)
        written.append((spec, path))
    if not failover:
        skipped.append((FAILOVER_FIGURE,
                        "no command-source change or station takeover in the run"))
    return written, skipped


