"""The analysis of a run on disk: ``report.md``, ``metrics.json`` and the figures.

:func:`analyze` reads a bag (:mod:`qf_analysis.loading`), computes the metrics
(:mod:`qf_analysis.metrics`), draws the figures (:mod:`qf_analysis.figures`) and
writes them with the Markdown report of :func:`render_report` into one folder.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from qf_bag.errors import BagError

from .data import RunData
from .errors import InputError
from .figures import FigureSpec, write_figures
from .loading import load_run
from .metrics import run_metrics
from .sampling import ALIGN_DT
from .tracking import compare_rows

ANALYSIS_DIR = "analysis"
"""Default output folder, inside the bag folder."""
REPORT = "report.md"
"""The Markdown report, in the output folder."""
METRICS = "metrics.json"
"""The metrics (schema: :func:`qf_analysis.metrics.run_metrics`), in the output folder."""


Metrics = dict[str, Any]
"""The dict of :func:`qf_analysis.metrics.run_metrics` (as in ``metrics.json``)."""


def _f(value: Any, fmt: str = ".2f") -> str:
    """A number for a table; '-' for null (not reached, unknown)."""
    return "-" if value is None else format(value, fmt)


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """A Markdown table, and a blank line."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines + [""]


def _header(metrics: Metrics) -> list[str]:
    lines = [f"# Analysis of `{Path(metrics['bag']).name}`", ""]
    note = f" ({metrics['mission_note']})" if metrics["mission_note"] else ""
    lines += [f"- bag: `{metrics['bag']}`",
              f"- mission: {metrics['mission'] or 'unknown'}{note}",
              f"- recorded: {_f(metrics['duration_s'], '.1f')} s"]
    for f, info in metrics["formations"].items():
        agents = ", ".join(f"quad{a}" for a in info["agents"])
        lines.append(f"- formation {f}: {info['scheme'] or 'unknown scheme'}, agents {agents}; "
                     f"mission time 0 at bag time {_f(info['mission_clock_offset_s'], '.3f')} s; "
                     f"legs from the {info['legs_from']}")
    calm = "none (calm air, exact odometry)"
    lines.append(f"- disturbance: {metrics.get('disturbance') or calm}")
    return lines + ["", "Times: bag time [s since the first message]; mission time [s] of each "
                    "formation.", ""]


def _data(metrics: Metrics) -> list[str]:
    lines = ["## Data", ""] + _table(
        ["topic", "type", "messages", "rate [Hz]", "largest gap [s]"],
        [[f"`{t}`", i["type"].split("/")[-1], str(i["count"]), _f(i["rate_hz"], ".1f"),
          _f(i["max_gap_s"], ".3f")] for t, i in metrics["topics"].items()])
    skipped = metrics.get("skipped_messages", {})
    if skipped:
        first = metrics.get("skipped_reasons", {})
        lines += [f"Skipped {sum(skipped.values())} messages that could not be decoded (left out "
                  "of every metric and figure; counted on the topics read):", ""]
        for topic, count in skipped.items():
            at = first.get(topic, {})
            lines.append(f"- `{topic}`: {count} (first at {_f(at.get('t'), '.3f')} s: "
                         f"{at.get('reason', '?')})")
        lines.append("")
    notes = metrics.get("file_notes", [])
    if notes:
        lines += [f"- bag file damaged: {note}" for note in notes] + [""]
    return lines


def _steps(metrics: Metrics) -> list[str]:
    lines = ["## Step response per leg", "",
             "Relative to the command change at each leg boundary (join: from the measured start "
             "position). Rise 10-90 %, overshoot in % of the change, settling into a 2 % band; "
             "track legs are ramps, so their rise time includes the ramp. '-' = not reached "
             "within the window.", ""]
    schemes = sorted({r["scheme"] for r in metrics["step_response"]})
    for scheme in schemes:
        rows = [r for r in metrics["step_response"] if r["scheme"] == scheme]
        lines += [f"### Scheme `{scheme}`", ""]
        lines += _table(["agent", "leg", "phase", "axis", "command [m]", "rise [s]",
                         "overshoot [%]", "settling [s]", "final error [m]"],
                        [[f"quad{r['agent']}", str(r["leg"]), r["phase"], r["axis"],
                          f"{_f(r['y_initial'])} -> {_f(r['y_final'])}", _f(r["rise_time_s"]),
                          _f(r["overshoot_pct"], ".1f"), _f(r["settling_time_s"]),
                          _f(r["final_error_m"], ".3f")] for r in rows])
    if not schemes:
        lines += ["No leg changed a command by the minimum step.", ""]
    return lines


def _formation_error(metrics: Metrics) -> list[str]:
    lines = ["## Formation error per phase", "", "‖position − commanded slot‖ from the agents' "
             "status (samples without a command left out).", ""]
    errors = metrics["formation_error"]
    for f in metrics["formations"]:
        rows = [r for r in errors["per_agent"] if str(r["formation"]) == f]
        total = [r for r in errors["per_formation"] if str(r["formation"]) == f]
        lines += [f"### Formation {f} ({metrics['formations'][f]['scheme'] or 'unknown scheme'})",
                  ""]
        if not rows:
            lines += ["No agent status with a command recorded.", ""]
            continue
        lines += _table(["agent", "phase", "RMS [m]", "max [m]", "samples"],
                        [[name, r["phase"], _f(r["rms_m"], ".3f"), _f(r["max_m"], ".3f"),
                          str(r["samples"])]
                         for name, r in [(f"quad{r['agent']}", r) for r in rows]
                         + [("**all**", r) for r in total]])
    return lines


def _effort(metrics: Metrics) -> list[str]:
    lines = ["## Control effort per scheme", "",
             "∫‖U‖² dt (trapezoid on the control messages' receive times) and peak ‖U‖; "
             "U mixes N and rad/s².", ""]
    effort = metrics["control_effort"]
    if not any(r["samples"] for r in effort["per_agent"]):
        lines += ["No control messages recorded.", ""]
    for scheme, entry in effort["per_scheme"].items():
        rows = [r for r in effort["per_agent"] if (r["scheme"] or "unknown") == scheme]
        phases = list(dict.fromkeys(p for r in rows for p in r["per_phase"]))
        lines += [f"### Scheme `{scheme}`", ""]
        lines += _table(["agent", "∫‖U‖² dt", "peak ‖U‖", "messages", "span [s]"]
                        + [f"in {p}" for p in phases],
                        [[f"quad{r['agent']}", _f(r["integral_u2"], ".3g"), _f(r["peak_u"], ".3g"),
                          str(r["samples"]), _f(r["duration_s"], ".1f")]
                         + [_f(r["per_phase"].get(p), ".3g") for p in phases] for r in rows]
                        + [["**mean per agent**", _f(entry["integral_u2_mean"], ".3g"),
                            _f(entry["peak_u"], ".3g"), "", ""] + ["" for _ in phases]])
    return lines


def _separation(metrics: Metrics) -> list[str]:
    lines = ["## Separation", ""]
    md = metrics["min_distance"]

    def closest(entry: dict[str, Any]) -> str:
        a, b = entry["agents"]
        return (f"{_f(entry['distance_m'])} m, quad{a} and quad{b}, at mission time "
                f"{_f(entry['mission_time'], '.1f')} s")

    if md["agents"]:
        lines.append(f"- minimum inter-agent distance: {closest(md)} "
                     f"(positions time-aligned on a {ALIGN_DT:g} s grid)")
        fl = md["in_flight"]
        if fl["agents"]:
            lines.append(f"- in flight (both above {_f(fl['min_altitude_m'], '.1f')} m): "
                         f"{closest(fl)}")
    else:
        lines.append("- minimum inter-agent distance: fewer than two agents with odometry")
    alt = metrics["altitude_separation"]
    if alt:
        lines.append(f"- altitude separation of the virtual leaders of formations "
                     f"{alt['formations'][0]} and {alt['formations'][1]}: minimum "
                     f"{_f(alt['min_abs_m'])} m at mission time "
                     f"{_f(alt['mission_time'], '.1f')} s, mean {_f(alt['mean_abs_m'])} m")
        over = alt["while_overlapping"]
        required = (f" (required: {_f(alt['required_m'], '.1f')} m)"
                    if alt["required_m"] is not None else "")
        if over:
            lines.append(f"- while their footprints overlap ({_f(over['seconds'], '.1f')} s, "
                         f"margin {_f(over['footprint_margin_m'], '.1f')} m): minimum "
                         f"{_f(over['min_abs_m'])} m at mission time "
                         f"{_f(over['mission_time'], '.1f')} s{required}")
        else:
            lines.append("- the formations' footprints never overlap (measured positions)")
    else:
        lines.append("- altitude separation: needs two formations with virtual leaders")
    return lines + [""]


def _failover(metrics: Metrics) -> list[str]:
    lines = ["## Failover", ""]
    fo = metrics["failover"]
    if fo["source_switches"]:
        lines += _table(["agent", "mission time [s]", "from", "to", "kind",
                         "since last command [s]", "uplink silent [s]"],
                        [[f"quad{s['agent']}", _f(s["mission_time"], ".2f"),
                          f"{s['from_source']} {s['from_station']}".strip(),
                          f"{s['to_source']} {s['to_station']}".strip(), s["kind"],
                          _f(s["delay_s"], ".2f"), _f(s["uplink_silence_s"], ".2f")]
                         for s in fo["source_switches"]])
    else:
        lines += ["No command-source change.", ""]
    if fo["station_changes"]:
        lines += _table(["station", "mission time [s]", "change", "formations", "covering",
                         "peer silent [s]", "note"],
                        [[f"station {c['formation']}", _f(c["mission_time"], ".2f"), c["kind"],
                          ", ".join(map(str, c["formations"])), f"{c['before']} -> {c['after']}",
                          _f(c["peer_silence_s"], ".2f"), c["note"]]
                         for c in fo["station_changes"]])
    else:
        lines += ["No station heartbeats.", ""]
    return lines


def _tracking(metrics: Metrics, others: Sequence[Metrics] = ()) -> list[str]:
    """Moving-slot tracking per formation, this run and ``others`` side by side."""
    runs = [(Path(m["bag"]).name, m.get("tracking", [])) for m in (metrics, *others)]
    rows = compare_rows(runs)
    if not rows:
        return []
    settle = metrics["tracking"][0]["settle_s"] if metrics.get("tracking") else None
    lines = ["## Tracking of the moving slots", "",
             "Formation error [m] in the track and sweep legs: RMS over the legs, RMS from "
             f"{_f(settle, '.0f')} s after each leg start (steady), largest; the join's "
             "largest overshoot; ∫‖Υ‖² dt in the moving legs, mean per agent. Feed-forward "
             "off is the paper's law.", ""]
    lines += _table(["run", "formation", "scheme", "feed-forward", "RMS", "steady RMS", "max",
                     "join overshoot [%]", "effort", "hover offset [m]"],
                    [[name, str(f), scheme or "unknown",
                      "unknown" if ff is None else ("on" if ff else "off (paper)"),
                      _f(rms, ".3f"), _f(steady, ".3f"), _f(peak, ".2f"), _f(over, ".2f"),
                      _f(effort, ".1f"), _f(offset, ".3f")]
                     for name, f, scheme, ff, rms, steady, peak, over, effort, offset in rows])
    lines += ["Hover offset: the mean formation error over the last 5 s of the hover legs "
              "(largest agent); under a steady wind the integral action brings it to zero.",
              ""]
    sweeps = metrics.get("sweep", [])
    if sweeps:
        lines += ["### Sweep against the predicted closed loop", "",
                  "Lateral amplitude ratio and phase lag fitted to each agent's sweep, next to "
                  "H(jω) of the law on its design model (python-control).", ""]
        lines += _table(["formation", "agent", "scheme", "feed-forward", "period [s]",
                         "ratio measured", "ratio predicted", "lag measured [°]",
                         "lag predicted [°]"],
                        [[str(r["formation"]), f"quad{r['agent']}", r["scheme"],
                          "on" if r["feedforward"] else "off (paper)", _f(r["period_s"], ".0f"),
                          _f(r["ratio_measured"], ".3f"), _f(r["ratio_predicted"], ".3f"),
                          _f(r["lag_measured_deg"], ".1f"), _f(r["lag_predicted_deg"], ".1f")]
                         for r in sweeps])
    return lines


def _figures(written: Sequence[tuple[FigureSpec, Path]],
             skipped: Sequence[tuple[FigureSpec, str]], out: Path) -> list[str]:
    lines = ["## Figures", ""]
    for spec, path in written:
        lines += [f"### {spec.title}", "", f"![{spec.title}]({path.relative_to(out).as_posix()})",
                  ""]
    if skipped:
        lines += ["Skipped:", ""]
        lines += [f"- `{spec.name}` ({spec.title}): {reason}" for spec, reason in skipped]
        lines.append("")
    return lines


def render_report(metrics: Metrics, written: Sequence[tuple[FigureSpec, Path]],
                  skipped: Sequence[tuple[FigureSpec, str]], out: Path,
                  others: Sequence[Metrics] = ()) -> str:
    """The Markdown report of ``metrics``.

    :param metrics: the run's metrics (:func:`qf_analysis.metrics.run_metrics`).
    :param written: figures written, embedded by their path relative to ``out``.
    :param skipped: figures not drawn, listed with the reason.
    :param out: the folder the report is written to.
    :param others: metrics of other runs to compare with (the tracking table).
    """
    lines = (_header(metrics) + _data(metrics) + _steps(metrics) + _formation_error(metrics)
             + _tracking(metrics, others) + _effort(metrics) + _separation(metrics)
             + _failover(metrics)
             + _figures(written, skipped, out))
    return "\n".join(lines)


def _load(bag: Path) -> RunData:
    """The run of a bag folder.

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
        raise InputError(f"{bag}: no qf topics (/formation*/quad*/..., "
                         "/formation*/ground_station/status) in the bag; found "
                         f"{', '.join(sorted(run.topic_counts)) or 'none'}")
    return run


def analyze(bag: Path, out: Path, compare: Sequence[Path] = ()) -> tuple[Metrics, list[Path]]:
    """Analyse ``bag`` into ``out``; return the metrics and the files written.

    :param bag: the bag folder.
    :param out: the output folder (created when missing).
    :param compare: other bag folders whose tracking the report shows beside this run's
        (e.g. the paper-exact run of the same mission).
    :return: the metrics and the paths written (report, metrics, figures).
    :raises InputError: when ``bag`` is not a folder, not a bag, or has no qf topics.
    """
    run = _load(bag)
    others = [run_metrics(_load(other)) for other in compare]
    out.mkdir(parents=True, exist_ok=True)
    metrics = run_metrics(run)
    written, skipped = write_figures(run, out, bool(metrics["failover"]["any"]))
    (out / METRICS).write_text(json.dumps(metrics, indent=2) + "\n")
    (out / REPORT).write_text(render_report(metrics, written, skipped, out, others))
    return metrics, [out / REPORT, out / METRICS] + [p for _, p in written]
