"""The benchmark result (``bench.json``'s dict) as a text table and as ``docs/performance.md``.

Pure: takes the result dict of :func:`qf_bench.suite.run_suite` and
renders it; the figure is drawn with matplotlib's Agg backend.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

FIGURE = "figures/bench_scaling.png"
"""The scaling figure, relative to the docs folder."""
NOT_AVAILABLE = "not available in this tree"
QUICK_NOTE = ("This page is from `make bench BENCH_ARGS=--quick`: one layout, the paper's "
              "seven quadcopters and seconds of flight, a check of the suite; its figures are "
              "not a measurement.")
KEPT_MARKER = "<!-- kept by make bench: measurements by hand below -->"
"""``docs/performance.md``: from this line on the page is kept when the bench rewrites it."""


def fmt(value: Any, digits: int = 2) -> str:
    """A cell: numbers with ``digits`` decimals, NaN and None as ``-``."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "-" if not math.isfinite(value) else f"{value:.{digits}f}"
    return str(value)


def table(headers: Sequence[str], rows: Sequence[Sequence[Any]], markdown: bool = False) -> str:
    """Rows under headers, columns padded; a Markdown pipe table when ``markdown``."""
    cells = [[fmt(c) for c in row] for row in rows]
    widths = [max([len(h)] + [len(r[i]) for r in cells]) for i, h in enumerate(headers)]
    if markdown:
        lines = ["| " + " | ".join(headers) + " |", "|" + "|".join(" --- " for _ in headers) + "|"]
        lines += ["| " + " | ".join(r) + " |" for r in cells]
        return "\n".join(lines)
    line = "  ".join(h.ljust(w) for h, w in zip(headers, widths))
    body = ["  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths)))
            for r in cells]
    return "\n".join([line, "  ".join("-" * w for w in widths), *body])


WALL_HEADERS = ("layout", "quads", "procs", "rate Hz", "missed %", "jitter p99 ms", "x timer",
                "CPU %/quad", "x ref", "RSS MB/quad", "x ref", "note")


def wall_rows(result: dict[str, Any]) -> list[list[Any]]:
    rows = []
    for r in result.get("wall", []):
        if r["status"] != "ok":
            rows.append([r["layout"], r["quads"]] + [None] * 9 + [f"{r['status']}: {r['reason']}"])
            continue
        rows.append([r["layout"], r["quads"], r["processes"], r["rate_hz"], r["missed_pct"],
                     r["jitter_p99_ms"], r["jitter_ratio"], r["cpu_pct_per_quad"],
                     r["cpu_pct_per_quad_ratio"], r["rss_mb_per_quad"], r["rss_mb_per_quad_ratio"],
                     "real time" if r["real_time"] else ""])
    return rows


def sections(result: dict[str, Any], markdown: bool) -> list[tuple[str, str]]:
    """(title, body) of every section, in the order printed."""
    out: list[tuple[str, str]] = []
    lat = result.get("latency", {})
    if "qf" in lat:
        q, b = lat["qf"], lat["pingpong"]
        body = table(("path", "p50 ms", "p99 ms", "samples"), [
            [f"qf odom -> control ({q['layout']}, {q['quads']} quads)", q["p50_ms"], q["p99_ms"],
             q["samples"]],
            ["rclpy ping-pong, 2 processes, 100 Hz", b["p50_ms"], b["p99_ms"], b["samples"]],
            ["ratio qf / ping-pong", lat["ratio_p50"], lat["ratio_p99"], None]], markdown)
    else:
        body = f"not measured: {lat.get('error', 'no result')}"
    out.append(("(a) control-path latency", body))
    held = result.get("largest_real_time", {})
    timer = result.get("pingpong", {}).get("timer", {})
    body = table(WALL_HEADERS, wall_rows(result), markdown)
    body += ("\n\nlargest fleet held in real time (>= 99.9 % of control periods): "
             + ", ".join(f"{k} {fmt(v)}" for k, v in held.items())
             + f"\nbaseline timer (ping-pong source, 100 Hz): jitter p99 "
             f"{fmt(timer.get('jitter_p99_ms'))} ms, missed {fmt(timer.get('missed_pct'))} %")
    out.append(("(b) wall clock, per layout and fleet size", body))
    lock = result.get("lockstep", {})
    if not lock.get("available"):
        body = f"{NOT_AVAILABLE} ({lock.get('reason', 'no --clock')})"
    else:
        body = table(("layout", "quads", "real-time factor", "x 7 quads", "note"), [
            [r["layout"], r["quads"], r.get("real_time_factor"), r.get("ratio"),
             "" if r["status"] == "ok" else f"{r['status']}: {r['reason']}"]
            for r in lock["rows"]], markdown)
    out.append(("(c) lockstep real-time factor", body))
    rec = result.get("recorder", {})
    rows = []
    for run in rec.get("runs", []):
        for k in run["kinds"]:
            rows.append([run["layout"], run["quads"], k["kind"], k["published"], k["recorded"],
                         k["recorded_pct"], "exact (seq)" if k["exact"] else "stamps (bound)",
                         run["mb_per_quad_minute"], run["ratio"]])
    out.append(("(d) recorder", table(("layout", "quads", "kind", "published", "recorded",
                                       "recorded %", "published is", "MB/quad-min", "x ref"),
                                      rows, markdown)))
    ana = result.get("analysis", {})
    if "seconds" in ana:
        body = table(("bag", "quads", "flight min", "analyze s", "s/flight min",
                      "10 min paper s (goal < 10)", "raw read s", "x raw read"),
                     [[ana["bag"], ana["quads"], ana["flight_min"], ana["seconds"],
                       ana["seconds_per_flight_min"], ana["projected_10_min_paper_s"],
                       ana["raw_read_s"], ana["ratio_to_raw_read"]]], markdown)
        body += (f"\nprojection: {ana.get('projection', 'upper bound')} (start-up "
                 f"{fmt(ana.get('startup_s'))} s, {fmt(ana.get('marginal_s_per_min'))} s per "
                 "flight minute)")
    else:
        body = f"not measured: {ana.get('error', 'no result')}"
    out.append(("(e) analyze_bag.py", body))
    return out


def machine_line(result: dict[str, Any]) -> str:
    m = result.get("machine", {})
    start = "/".join(f"{v:.2f}" for v in m.get("load_average_start", []))
    end = "/".join(f"{v:.2f}" for v in m.get("load_average_end", []))
    return (f"{m.get('nproc')} cores, {m.get('cpu_model')}, Python {m.get('python')}; "
            f"load average {start} at start, {end} at end; started {result.get('started_utc')}")


def render_text(result: dict[str, Any]) -> str:
    """The table ``tools/bench.py`` prints."""
    parts = [f"qf bench: {machine_line(result)}"]
    for title, body in sections(result, markdown=False):
        parts += ["", title, body]
    return "\n".join(parts)


def plot(result: dict[str, Any], path: Path) -> Path:
    """Quadcopters against real-time factor and against missed control periods."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    ok = [r for r in result.get("wall", []) if r["status"] == "ok"]
    lock = [r for r in result.get("lockstep", {}).get("rows", []) if r["status"] == "ok"]
    for layout in dict.fromkeys(r["layout"] for r in ok + lock):
        mine = sorted((r for r in ok if r["layout"] == layout), key=lambda r: r["quads"])
        steps = sorted((r for r in lock if r["layout"] == layout), key=lambda r: r["quads"])
        if steps:
            left.plot([r["quads"] for r in steps], [r["real_time_factor"] for r in steps], "o-",
                      label=f"{layout} lockstep")
        if mine:
            left.plot([r["quads"] for r in mine], [r["rate_hz"] / 100.0 for r in mine], "s--",
                      label=f"{layout} wall (rate / 100 Hz)")
            right.plot([r["quads"] for r in mine], [max(r["missed_pct"], 1e-3) for r in mine],
                       "o-", label=layout)
    left.set(xlabel="quadcopters", ylabel="real-time factor", xscale="log",
             title="real-time factor")
    right.set(xlabel="quadcopters", ylabel="missed control periods [%]", xscale="log",
              yscale="log", title="missed periods (wall clock)")
    right.axhline(100 - 99.9, color="grey", linestyle=":", label="real-time limit (0.1 %)")
    for axis in (left, right):
        axis.grid(True, which="both", alpha=0.3)
        axis.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def render_markdown(result: dict[str, Any]) -> str:
    """``docs/performance.md`` of one result."""
    lines = [
        "# Performance", "",
        "Written by `make bench` (`tools/bench.py`); the numbers are in `bench.json`. "
        "Machines are shared and noisy, so every figure is given with a ratio against a "
        "baseline measured in the same bench run: latency and jitter against a bare rclpy "
        "ping-pong of the same message types between two processes at 100 Hz, CPU, memory "
        "and bag size against the reference run (the paper's seven quadcopters, first layout), "
        "lockstep against seven quadcopters of the same layout, the analysis against a raw "
        "read of the same bag. Compare ratios across machines, not absolute numbers.", "",
        f"Machine: {machine_line(result)}.", "",
        *([QUICK_NOTE, ""] if result.get("options", {}).get("quick") else []),
        "Missed control periods: a gap between consecutive control stamps of one agent "
        "longer than 1.5 periods counts round(gap / period) - 1 missed periods; a run holds "
        "real time when it kept at least 99.9 % of its periods. The window is the flight, "
        "from 2 s after the graph is up to the end of `--duration`. CPU and RSS are summed "
        "over the run's processes (found by its ROS_DOMAIN_ID in /proc/PID/environ) and "
        "divided by the quadcopters; CPU is % of one core.", "",
        "Control-path latency: each control's receive time at the recorder minus the stamp of "
        "the odometry it was computed from (the latest odometry stamped at or before the "
        "control's stamp). The recorder stamps a message when its callback runs, so a busy "
        "recorder adds its own queueing to the figure: it is an upper bound of what the plant "
        "sees. Recorder counts: uplink `seq` numbers are consecutive per station, so their "
        "gaps are exact losses; for odometry and control the published count is inferred "
        "from the stamps' periods, which also counts periods the publisher itself missed "
        "(a bound on the losses, not a measure).", "",
        "Runs: the paper scenario for 7 quadcopters, generated fleets (`tools/make_mission.py`, "
        "7 per formation where 7 divides the size, else near-square) for the others. A size "
        "is skipped when it needs more processes than 20 per core, when a smaller fleet of "
        "the same layout already missed more than 5 % of its periods, or when the time "
        "budget is spent; the table says which.", "",
        f"![quadcopters against real-time factor and missed periods]({FIGURE})", ""]
    for title, body in sections(result, markdown=True):
        lines += [f"## {title}", "", body, ""]
    return "\n".join(lines)


def write_docs(result: dict[str, Any], docs: Path) -> list[Path]:
    """Write ``docs/performance.md`` and its figure; return the files written.

    What the page holds after a line :data:`KEPT_MARKER` (measurements written by
    hand, with their commands and conditions) is kept below the new tables.
    """
    docs.mkdir(parents=True, exist_ok=True)
    page = docs / "performance.md"
    kept = ""
    if page.is_file():
        old = page.read_text(encoding="utf-8")
        at = old.find(KEPT_MARKER)
        kept = "" if at < 0 else "\n" + old[at:]
    page.write_text(render_markdown(result) + kept, encoding="utf-8")
    return [page, plot(result, docs / FIGURE)]
