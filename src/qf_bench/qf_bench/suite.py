"""The benchmark's plan of runs, running them, and the result (``bench.json``).

Every figure is reported with a ratio against a baseline measured in the same
bench run, because the machines are shared and noisy:

* control-path latency against a bare rclpy ping-pong (:mod:`.pingpong`);
* period jitter against the ping-pong's own 100 Hz timer;
* CPU, memory and bag size per quadcopter against the reference run (the
  paper's seven quadcopters in the first layout asked for);
* lockstep real-time factor against the seven-quadcopter run of its layout;
* the analysis time against a raw read of the same bag.
"""

from __future__ import annotations

import json
import math
import os
import platform
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from qf_bag.columns import open_bag

from . import stats
from .bags import read_bag
from .procs import RunProcesses, domains_in_use, usage

LAYOUTS = ("per-node", "per-quadcopter", "per-formation", "pool")
WALL_SIZES = (7, 14, 28, 49, 100)
LOCKSTEP_SIZES = (7, 49, 100, 200)
PAPER_QUADS = 7
PAPER_FORMATIONS = 2  # the triangle and the parallelogram
PAPER_MISSION = Path("missions/paper_scenario.yaml")
PROCESSES_PER_CORE = 20
"""More processes than this per core are not started (the size is skipped)."""
GIVE_UP_PCT = 5.0
"""A layout that missed more control periods [%] is not tried with more quadcopters."""
LOCKSTEP_GIVE_UP_RTF = 0.05
"""A layout slower than this in lockstep is not tried with more quadcopters."""
WALL_SHARE = 0.65
LOCKSTEP_SHARE = 0.92
WARMUP = 2.0  # [s] after the graph is up before the measurement window opens
SAMPLE_PERIOD = 0.5  # [s] between /proc snapshots
GRAPH_UP = "graph up after"
Say = Callable[[str], None]


@dataclass(frozen=True)
class Options:
    """What to run (``tools/bench.py`` options)."""

    sizes: tuple[int, ...] = WALL_SIZES
    layouts: tuple[str, ...] = LAYOUTS
    lockstep_sizes: tuple[int, ...] = LOCKSTEP_SIZES
    duration: float = 20.0  # [s] of flight per fleet run
    reference_duration: float = 60.0  # [s] of flight of the reference run
    lockstep_duration: float = 5.0  # [s] of simulated flight per lockstep run
    pingpong_duration: float = 20.0  # [s]
    max_processes: int = PROCESSES_PER_CORE * (os.cpu_count() or 1)
    keep_bags: bool = False
    quick: bool = False
    budget: float = 20 * 60.0
    """[s] the whole suite aims at: wall-clock runs start only in the first
    :data:`WALL_SHARE` of it, lockstep runs only before :data:`LOCKSTEP_SHARE`."""


def quick_options(layouts: tuple[str, ...] | None = None) -> Options:
    """One layout, the paper's seven quadcopters, a few seconds of flight."""
    return Options(sizes=(PAPER_QUADS,), layouts=(layouts or LAYOUTS)[:1],
                   lockstep_sizes=(PAPER_QUADS,), duration=5.0, reference_duration=5.0,
                   lockstep_duration=2.0, pingpong_duration=3.0, quick=True, budget=3600.0)


def fleet_shape(quads: int) -> tuple[int, int]:
    """(formations, quadcopters per formation) of a generated fleet of ``quads``.

    Seven per formation when it divides, else the divisor nearest the square
    root (10 x 10 for 100, 20 x 10 for 200), so formations stay small.
    """
    if quads < 1:
        raise ValueError(f"fleet size: expected >= 1, found {quads}")
    if quads % 7 == 0:
        return quads // 7, 7
    agents = min((d for d in range(1, quads + 1) if quads % d == 0),
                 key=lambda d: (abs(d - math.sqrt(quads)), -d))
    return quads // agents, agents


def formation_count(quads: int) -> int:
    """Formations of the mission :func:`mission_for` flies with ``quads`` quadcopters."""
    return PAPER_FORMATIONS if quads == PAPER_QUADS else fleet_shape(quads)[0]


def process_count(layout: str, quads: int, formations: int, cores: int) -> int:
    """Processes a run starts: recorder and stations alone, then by ``layout``."""
    alone = 1 + formations
    groups = {"per-node": 2 * quads, "per-quadcopter": quads,
              "per-formation": formations, "pool": min(cores, quads)}
    return alone + groups[layout]


def machine() -> dict[str, Any]:
    """nproc, CPU model, load average, Python and platform."""
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"nproc": os.cpu_count(), "cpu_model": model or platform.processor(),
            "load_average_start": list(os.getloadavg()), "python": platform.python_version(),
            "platform": platform.platform()}


def free_domain() -> int:
    """A ROS_DOMAIN_ID in 1..101 that no readable process uses now."""
    used = domains_in_use()
    free = [d for d in range(1, 102) if d not in used]
    return random.Random(time.time_ns()).choice(free or list(range(1, 102)))


@dataclass
class RunOutcome:
    """One ``run_mission.py`` run seen from outside.

    :ivar bag: its bag folder (None when none was written).
    :ivar code: exit code.
    :ivar graph_up: when it printed that the graph is up [s, ``time.time()``]; None if never.
    :ivar ended: when it exited [s].
    :ivar procs: the /proc samples of its processes.
    :ivar summary: its ``summary.json``, when written.
    """

    bag: Path | None
    code: int
    graph_up: float | None
    ended: float
    procs: RunProcesses
    summary: dict[str, Any] = field(default_factory=dict)
    tail: list[str] = field(default_factory=list)


def run_mission(root: Path, mission: Path, bag_dir: Path, layout: str, duration: float,
                extra: tuple[str, ...] = (), timeout: float = 600.0,
                flight: float | None = None) -> RunOutcome:
    """Fly ``mission`` with ``tools/run_mission.py`` and sample its processes meanwhile.

    The run gets a free ROS_DOMAIN_ID; after ``timeout`` [s] it is sent SIGINT
    (it then stops its nodes and still writes the bag). With ``flight`` [s] the
    run is stopped so, ``flight`` seconds after its graph is up, however long
    the start took (the mission clock may start before the whole graph is up).
    """
    domain = free_domain()
    bag_dir.mkdir(parents=True, exist_ok=True)
    before = set(bag_dir.iterdir())
    command = [sys.executable, str(root / "tools/run_mission.py"), "--mission", str(mission),
               "--duration", f"{duration:g}", "--bag-dir", str(bag_dir), "--quiet",
               "--layout", layout, "--domain-id", str(domain), "--startup-timeout", "240",
               *extra]
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain)}
    child = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             stdin=subprocess.DEVNULL, env=env, text=True, cwd=root)
    lines: list[str] = []
    graph_up: list[float] = []

    def read() -> None:
        assert child.stdout is not None
        for line in child.stdout:
            lines.append(line.rstrip())
            if GRAPH_UP in line and not graph_up:
                graph_up.append(time.time())

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    procs = RunProcesses(domain, child.pid)
    deadline = time.monotonic() + timeout
    interrupted = False
    while child.poll() is None:
        procs.sample()
        late = flight is not None and bool(graph_up) and time.time() > graph_up[0] + flight
        if (late or time.monotonic() > deadline) and not interrupted:
            child.send_signal(signal.SIGINT)
            interrupted = True
        time.sleep(SAMPLE_PERIOD)
    reader.join(timeout=5)
    ended = time.time()
    bags = sorted(p for p in set(bag_dir.iterdir()) - before
                  if p.is_dir() and (p / "metadata.yaml").is_file())
    bag = bags[-1] if bags else None
    summary: dict[str, Any] = {}
    if bag is not None and (bag / "summary.json").is_file():
        summary = json.loads((bag / "summary.json").read_text())
    return RunOutcome(bag, child.returncode, graph_up[0] if graph_up else None, ended, procs,
                      summary, lines[-15:])


def offers_lockstep(root: Path) -> bool:
    """Whether ``run_mission.py --help`` offers ``--clock``."""
    done = subprocess.run([sys.executable, str(root / "tools/run_mission.py"), "--help"],
                          capture_output=True, text=True, cwd=root, check=False)
    return "--clock" in done.stdout


def mission_for(root: Path, quads: int, work: Path) -> Path:
    """The paper scenario for seven quadcopters, else a generated fleet mission."""
    if quads == PAPER_QUADS:
        return root / PAPER_MISSION
    formations, agents = fleet_shape(quads)
    out = work / f"fleet-{formations}x{agents}.yaml"
    if not out.is_file():
        subprocess.run([sys.executable, str(root / "tools/make_mission.py"), "--formations",
                        str(formations), "--agents", str(agents), "--out", str(out)],
                       check=True, cwd=root, capture_output=True)
    return out


def pingpong(duration: float) -> dict[str, Any]:
    """The ping-pong baseline: round-trip percentiles and the source timer's periods."""
    domain = free_domain()
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain)}
    module = [sys.executable, "-m", "qf_bench.pingpong"]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "pingpong.json"
        echo = subprocess.Popen([*module, "--role", "echo"], env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            done = subprocess.run([*module, "--role", "source", "--duration", f"{duration:g}",
                                   "--out", str(out)], env=env, capture_output=True, text=True,
                                  timeout=duration + 90, check=False)
        finally:
            echo.send_signal(signal.SIGINT)
            try:
                echo.wait(10)
            except subprocess.TimeoutExpired:
                echo.kill()
        if done.returncode != 0 or not out.is_file():
            return {"error": (done.stderr or "no samples").strip()[-300:]}
        data = json.loads(out.read_text())
    latency = (np.asarray(data["received_ns"], dtype=np.int64)
               - np.asarray(data["stamps_ns"], dtype=np.int64))
    p50, p99 = stats.percentiles_ms(latency)
    timer = stats.period_stats(np.asarray(data["ticks_ns"], dtype=np.int64),
                               1.0 / float(data["rate_hz"]))
    return {"samples": len(latency), "p50_ms": p50, "p99_ms": p99,
            "timer": {**asdict(timer), "missed_pct": timer.missed_pct}}


def raw_read_seconds(bag: Path) -> float:
    """Time to read every message of ``bag`` without decoding any [s]."""
    started = time.perf_counter()
    with open_bag(bag) as reader:
        for _ in reader.messages():
            pass
    return time.perf_counter() - started


def time_analysis(root: Path, bag: Path) -> tuple[float, int]:
    """(seconds, exit code) of ``tools/analyze_bag.py`` on ``bag``, as a user runs it."""
    with tempfile.TemporaryDirectory() as tmp:
        started = time.perf_counter()
        done = subprocess.run([sys.executable, str(root / "tools/analyze_bag.py"), str(bag),
                               "--out", tmp], capture_output=True, text=True, cwd=root,
                              check=False)
        return time.perf_counter() - started, done.returncode


def analysis_time(root: Path, bag: Path, flight_s: float, quads: int,
                  short: tuple[Path, float] | None = None) -> dict[str, Any]:
    """(e): ``tools/analyze_bag.py`` on the longest bag, per flight minute, and projected
    to 10 minutes of the paper's seven quadcopters.

    With ``short`` (a shorter bag of as many quadcopters and its flight [s]) the
    two times give the start-up cost and the cost per minute apart; without, the
    projection scales the whole time, start-up included (an upper bound).
    """
    seconds, code = time_analysis(root, bag)
    raw = raw_read_seconds(bag)
    minutes = flight_s / 60.0
    per_minute = seconds / minutes if minutes > 0 else float("nan")
    fixed, marginal = 0.0, per_minute
    if short is not None:
        short_s, _ = time_analysis(root, short[0])
        fixed_slope = np.polyfit([short[1] / 60.0, minutes], [short_s, seconds], 1)
        marginal, fixed = float(fixed_slope[0]), max(0.0, float(fixed_slope[1]))
    return {"bag": bag.name, "quads": quads, "flight_min": minutes, "seconds": seconds,
            "exit_code": code, "seconds_per_flight_min": per_minute,
            "startup_s": fixed, "marginal_s_per_min": marginal,
            "projected_10_min_paper_s": fixed + marginal * 10 * PAPER_QUADS / quads,
            "projection": "start-up + per minute" if short else "upper bound",
            "raw_read_s": raw, "ratio_to_raw_read": stats.ratio(seconds, raw)}


def wall_row(layout: str, quads: int, outcome: RunOutcome, duration: float,
             reference: dict[str, Any] | None, baseline_jitter_ms: float) -> dict[str, Any]:
    """One cell of section (b) from a finished run."""
    row: dict[str, Any] = {"layout": layout, "quads": quads, "status": "ok", "reason": "",
                           "exit_code": outcome.code,
                           "bag": outcome.bag.name if outcome.bag else ""}
    if outcome.bag is None or outcome.graph_up is None:
        row.update(status="failed", reason="graph never up" if outcome.bag else "no bag",
                   log=outcome.tail)
        return row
    start = outcome.graph_up + WARMUP
    end = min(outcome.graph_up + duration, outcome.ended)
    # the run is stopped at graph up + duration; its nodes stop after that
    if end <= start:
        row.update(status="failed", reason="flight shorter than the warm-up", log=outcome.tail)
        return row
    bag = read_bag(outcome.bag, (int(start * 1e9), int(end * 1e9)))
    start, end = bag.window_ns[0] * 1e-9, bag.window_ns[1] * 1e-9
    if end - start < 1.0:
        row.update(status="failed", reason="no control window of every agent", log=outcome.tail)
        return row
    cpu_s, rss, processes = usage(outcome.procs.snapshots, start, end)
    window = end - start
    control = bag.control
    first_sample = outcome.procs.snapshots[0].time if outcome.procs.snapshots else math.nan
    p50, p99 = stats.percentiles_ms(bag.latency_ns)
    per_minute = bag.megabytes / quads / (bag.span_s / 60.0) if bag.span_s else math.nan
    row.update(
        processes=processes, window_s=window, graph_up_s=outcome.graph_up - first_sample,
        rate_hz=control.rate_hz, missed=control.missed, periods=control.periods,
        missed_pct=control.missed_pct, jitter_p99_ms=control.jitter_p99_ms,
        real_time=bool(control.held_pct >= stats.REAL_TIME_SHARE),
        cpu_pct_per_quad=100.0 * cpu_s / window / quads, rss_mb_per_quad=rss / 1e6 / quads,
        latency_p50_ms=p50, latency_p99_ms=p99, mb_per_quad_minute=per_minute, span_s=bag.span_s,
        kinds=[{**asdict(k), "recorded_pct": k.recorded_pct} for k in bag.kinds],
        latency_samples=len(bag.latency_ns))
    row["jitter_ratio"] = stats.ratio(row["jitter_p99_ms"], baseline_jitter_ms)
    base = reference or row
    for key in ("cpu_pct_per_quad", "rss_mb_per_quad", "mb_per_quad_minute"):
        row[f"{key}_ratio"] = stats.ratio(row[key], base.get(key, float("nan")))
    return row


def skipped(layout: str, quads: int, reason: str) -> dict[str, Any]:
    return {"layout": layout, "quads": quads, "status": "skipped", "reason": reason}


def largest_real_time(rows: list[dict[str, Any]],
                      layouts: tuple[str, ...]) -> dict[str, int | None]:
    """Per layout, the largest fleet that held >= 99.9 % of its control periods."""
    held: dict[str, int | None] = {layout: None for layout in layouts}
    for row in rows:
        if row.get("real_time") and (held[row["layout"]] or 0) < row["quads"]:
            held[row["layout"]] = row["quads"]
    return held


def run_suite(root: Path, options: Options, work: Path, say: Say) -> dict[str, Any]:
    """Every section of the benchmark; the result is what ``bench.json`` holds."""
    began = time.monotonic()
    result: dict[str, Any] = {"machine": machine(), "options": asdict(options),
                              "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    cores = os.cpu_count() or 1
    bag_dir = work / "bags"
    say(f"ping-pong baseline, {options.pingpong_duration:g} s")
    base = pingpong(options.pingpong_duration)
    result["pingpong"] = base
    base_jitter = base.get("timer", {}).get("jitter_p99_ms", float("nan"))
    reference_key = (options.layouts[0],
                     PAPER_QUADS if PAPER_QUADS in options.sizes else options.sizes[0])
    order = [reference_key] + [(lay, q) for lay in options.layouts for q in options.sizes
                               if (lay, q) != reference_key]
    rows: dict[tuple[str, int], dict[str, Any]] = {}
    given_up: dict[str, str] = {}
    reference: dict[str, Any] | None = None
    for layout, quads in order:
        formations = formation_count(quads)
        count = process_count(layout, quads, formations, cores)
        if count > options.max_processes:
            reason = f"{count} processes > {options.max_processes} ({PROCESSES_PER_CORE}/core)"
            rows[layout, quads] = skipped(layout, quads, reason)
            continue
        if layout in given_up:
            rows[layout, quads] = skipped(layout, quads, given_up[layout])
            continue
        if time.monotonic() - began > WALL_SHARE * options.budget and rows:
            rows[layout, quads] = skipped(layout, quads, f"time budget ({options.budget:g} s)")
            continue
        is_reference = (layout, quads) == reference_key
        duration = options.reference_duration if is_reference else options.duration
        say(f"wall clock: {quads} quadcopters, {layout}, {count} processes, {duration:g} s")
        outcome = run_mission(root, mission_for(root, quads, work), bag_dir, layout,
                              duration + 3600, extra=("--clock", "wall"),
                              timeout=300 + 3 * duration, flight=duration)
        row = wall_row(layout, quads, outcome, duration, reference, base_jitter)
        row["flight_s"] = duration
        rows[layout, quads] = row
        if (layout, quads) == reference_key:
            reference = row
            result["reference"] = {"layout": layout, "quads": quads, "bag": str(outcome.bag)}
        say(f"  -> {row['status']} {row.get('reason', '')} missed "
            f"{row.get('missed_pct', float('nan')):.2f} %")
        if row["status"] != "ok" or row["missed_pct"] > GIVE_UP_PCT:
            given_up[layout] = (f"{quads} quadcopters already "
                                + (row["status"] if row["status"] != "ok"
                                   else f"missed {row['missed_pct']:.1f} %"))
    wall = [rows[lay, q] for lay in options.layouts for q in sorted(options.sizes)]
    result["wall"] = wall
    result["largest_real_time"] = largest_real_time(wall, options.layouts)
    result["latency"] = latency_section(reference, base)
    result["recorder"] = recorder_section(reference, wall)
    result["lockstep"] = lockstep_section(root, options, work, cores, say,
                                          began + LOCKSTEP_SHARE * options.budget)
    longest = max((r for r in wall if r["status"] == "ok"),
                  key=lambda r: (r["span_s"], r["quads"]), default=None)
    if longest is not None:
        say(f"analyze_bag.py on {longest['bag']}")
        shorter = [r for r in wall if r["status"] == "ok" and r["quads"] == longest["quads"]
                   and r["span_s"] < 0.6 * longest["span_s"]]
        short = min(shorter, key=lambda r: r["span_s"], default=None)
        result["analysis"] = analysis_time(
            root, bag_dir / longest["bag"], longest["span_s"], longest["quads"],
            None if short is None else (bag_dir / short["bag"], short["span_s"]))
    else:
        result["analysis"] = {"error": "no run finished"}
    result["machine"]["load_average_end"] = list(os.getloadavg())
    if not options.keep_bags:
        shutil.rmtree(bag_dir, ignore_errors=True)
    return result


def latency_section(reference: dict[str, Any] | None, base: dict[str, Any]) -> dict[str, Any]:
    """(a): the reference run's control-path latency against the ping-pong's."""
    if reference is None or reference.get("status") != "ok":
        return {"error": "the reference run did not finish"}
    qf = {"layout": reference["layout"], "quads": reference["quads"],
          "p50_ms": reference["latency_p50_ms"], "p99_ms": reference["latency_p99_ms"],
          "samples": reference["latency_samples"]}
    return {"qf": qf, "pingpong": {k: base.get(k) for k in ("p50_ms", "p99_ms", "samples")},
            "ratio_p50": stats.ratio(qf["p50_ms"], base.get("p50_ms", float("nan"))),
            "ratio_p99": stats.ratio(qf["p99_ms"], base.get("p99_ms", float("nan")))}


def recorder_section(reference: dict[str, Any] | None,
                     wall: list[dict[str, Any]]) -> dict[str, Any]:
    """(d): published against recorded per topic kind, bag MB per quadcopter-minute."""
    ok = [r for r in wall if r["status"] == "ok"]
    ref = None
    if reference is not None and reference.get("status") == "ok":
        ref = {key: reference[key] for key in ("layout", "quads", "kinds", "mb_per_quad_minute")}
    return {"reference": ref,
            "runs": [{"layout": r["layout"], "quads": r["quads"], "kinds": r["kinds"],
                      "mb_per_quad_minute": r["mb_per_quad_minute"],
                      "ratio": r["mb_per_quad_minute_ratio"]} for r in ok]}


def lockstep_section(root: Path, options: Options, work: Path, cores: int,
                     say: Say, until: float) -> dict[str, Any]:
    """(c): lockstep real-time factor per layout and size, when ``--clock`` exists.

    :param until: no run starts after this ``time.monotonic()``.
    """
    if not offers_lockstep(root):
        return {"available": False, "reason": "run_mission.py has no --clock in this tree",
                "rows": []}
    rows: list[dict[str, Any]] = []
    for layout in options.layouts:
        first: float | None = None
        stop = ""
        for quads in sorted(options.lockstep_sizes):
            formations = formation_count(quads)
            count = process_count(layout, quads, formations, cores)
            if time.monotonic() > until and not stop:
                stop = f"time budget ({options.budget:g} s)"
            if count > options.max_processes or stop:
                rows.append(skipped(layout, quads, stop or f"{count} processes > "
                                    f"{options.max_processes}"))
                continue
            say(f"lockstep: {quads} quadcopters, {layout}, {options.lockstep_duration:g} s sim")
            outcome = run_mission(root, mission_for(root, quads, work), work / "bags", layout,
                                  options.lockstep_duration, extra=("--clock", "lockstep"),
                                  timeout=240 + 20 * options.lockstep_duration)
            value = outcome.summary.get("real_time_factor")
            rtf = float(value) if isinstance(value, int | float) else math.nan
            if first is None and quads == PAPER_QUADS:
                first = rtf
            ran = math.isfinite(rtf)
            rows.append({"layout": layout, "quads": quads, "status": "ok" if ran else "failed",
                         "reason": "" if ran else "no real_time_factor",
                         "real_time_factor": rtf, "exit_code": outcome.code,
                         "ratio": stats.ratio(rtf, first if first is not None else float("nan"))})
            if not math.isfinite(rtf) or rtf < LOCKSTEP_GIVE_UP_RTF:
                stop = f"{quads} quadcopters already at real-time factor {rtf:.3g}"
    return {"available": True, "rows": rows}
