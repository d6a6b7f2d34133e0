"""Soak: the paper's scenario in a loop (``missions/soak.yaml``) on lockstep sim time.

Opt-in: ``make test-soak`` (and ``make test-long``) fly 10 minutes of sim time
(``QF_SOAK_MINUTES=M`` flies M), ``QF_SOAK=1`` flies 120 (two hours). It is not in
``make test``: its 10 minutes take 8.5 minutes of wall time on 2 cores with the
machine to itself, and the rest of the suite about 15, beyond CI's 20-minute budget.
The run's processes are sampled from ``/proc`` at each progress line of
``run_mission.py`` (every 5 wall seconds), tagged with the sim time of that line.
Warm-up is the first loop of both formations (226 s of sim time); after it, in every
process of the run:

* the resident set grows by less than 5 % over its value at the end of warm-up;
* the open file descriptors stay at their count at the end of warm-up. The recorder
  splits its bag every 600 s of its clock (``max_bag_duration``), closing one file as
  it opens the next, so no step is allowed to any process;

and no process starts or ends (a respawn). The bag, once the recorder's split and
the containers' parts are joined, holds exactly one odometry message per
quadcopter per lockstep step, at the steps ``/clock`` has (which the recorder
records itself), none missing and none twice; and every quadcopter is in its slot
(formation error under 1 m) at the end of every hover its formation finished, one
per loop. The wall time and real-time factor are printed at the end of the test run.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from qf_analysis.loading import Stream, load_run
from qf_bag.columns import read_columns
from qf_bench.procs import RunProcesses, Snapshot
from qf_bench.soak import soak_resources
from qf_core.vocabulary import Phase
from qf_mission import Mission, load_mission

from .conftest import BEHAVIOUR_RUN, ROOT, SUMMARY_PROPERTY, free_domain_id

MISSION = ROOT / "missions" / "soak.yaml"
SOAK_ENV = ("120" if os.environ.get("QF_SOAK") == "1"
            else os.environ.get("QF_SOAK_MINUTES") or None)
MINUTES = float(SOAK_ENV or "10")
"""Sim minutes flown: 120 with ``QF_SOAK=1``, else ``QF_SOAK_MINUTES``."""
RSS_GROWTH = 0.05
"""Largest RSS growth after warm-up, of any process [1]."""
SLOT_TOLERANCE = 1.0
"""[m] formation error allowed at the end of a hover (run_mission's --tolerance)."""
STEP_NS = 10_000_000
"""[ns] one lockstep step."""
TWO_HOURS = 7200.0
"""[s] of sim time: the soak of ``QF_SOAK=1``, to which the growth rates are projected."""
PROGRESS = re.compile(r"sim=\s*([\d.]+) s")


def warm_up_end(mission: Mission) -> float:
    """Mission time [s] at which every formation has flown its first loop (back at the
    start of its plan)."""
    ends = []
    for formation in mission.formations:
        back = next(leg for leg in formation.legs[1:] if leg.end == formation.start)
        ends.append(back.end_time)
    return max(ends)


def stamps(bag: Path, topic_end: str, fields: tuple[str, str]) -> dict[str, np.ndarray]:
    """Topic (ending in ``topic_end``) -> its time stamps [ns], as recorded."""
    read = read_columns(bag, lambda topic, _t: fields if topic.endswith(topic_end) else ())
    return {topic: cols.fields[fields[0]].astype(np.int64) * 10**9 + cols.fields[fields[1]]
            for topic, cols in read.columns.items()}


def fly_sampled(duration: float, bags: Path) -> tuple[subprocess.CompletedProcess[str],
                                                      list[tuple[float, Snapshot]],
                                                      RunProcesses, float]:
    """Fly the soak, sampling its processes at every progress line; (the run, the
    samples tagged with sim time [s], the sampler, the wall time [s])."""
    domain = free_domain_id()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")  # progress lines as they are printed
    command = [sys.executable, str(ROOT / "tools" / "run_mission.py"), "--mission",
               str(MISSION), "--bag-dir", str(bags), *BEHAVIOUR_RUN,
               "--duration", f"{duration:g}"]
    began = time.monotonic()
    run = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                           env=env, cwd=ROOT)
    procs = RunProcesses(domain, run.pid)
    samples: list[tuple[float, Snapshot]] = []
    lines = []
    limit = 600 + 10 * duration  # [s; wall] a real-time factor of 0.1 at least
    watchdog = threading.Timer(limit, run.kill)  # a run that hangs prints nothing
    watchdog.start()
    assert run.stdout is not None
    try:
        for line in run.stdout:
            lines.append(line)
            progress = PROGRESS.search(line)
            if progress:
                samples.append((float(progress[1]), procs.sample()))
        run.wait()
    finally:
        watchdog.cancel()
        if run.poll() is None:
            run.kill()
            run.wait()
    if time.monotonic() - began >= limit:
        pytest.fail(f"the soak did not end within {limit:.0f} s; killed")
    return (subprocess.CompletedProcess(command, run.returncode, "".join(lines), ""), samples,
            procs, time.monotonic() - began)


def check_resources(samples: list[tuple[float, Snapshot]], warm: float,
                    names: dict[int, str]) -> None:
    """Every process after warm-up: RSS within 5 %, the same descriptors, none new or gone."""
    resources = soak_resources(samples, warm, names)
    for drift in resources.drifts:  # the rate says what a short soak cannot (not asserted)
        print(f"{drift.describe()}; at this rate "
              f"{100 * drift.projected_growth(TWO_HOURS - warm):+.1f} % after 2 h")
    assert not resources.started_after and not resources.ended_after, resources
    assert len(resources.drifts) >= 5  # run_mission, recorder, 2 stations, 2 containers
    for drift in resources.drifts:
        assert drift.samples > 0, drift.describe()
        assert drift.rss_growth < RSS_GROWTH, drift.describe()
        assert drift.fds_constant, drift.describe()


def check_messages(bag: Path, mission: Mission, duration: float) -> None:
    """Every lockstep step on /clock (the recorder), and one odometry message per
    quadcopter per step (the parts), none lost, none twice.

    The clock sends a step's /clock again when its acknowledgements are slow (its
    readers are best effort), so /clock may hold a step twice, as it was published;
    the steps are its distinct stamps.
    """
    clock = stamps(bag, "/clock", ("clock.sec", "clock.nanosec"))["/clock"]
    steps = np.unique(clock)
    assert np.all(np.diff(clock) >= 0), "/clock recorded out of order"
    assert np.all(np.diff(steps) == STEP_NS), "the recorder lost a step's /clock"
    assert len(steps) * STEP_NS >= duration * 1e9
    odometry = stamps(bag, "/odom", ("header.stamp.sec", "header.stamp.nanosec"))
    assert len(odometry) == sum(len(f.agents) for f in mission.formations)
    for topic, odom in odometry.items():
        assert np.array_equal(odom, steps), (
            f"{topic}: {len(odom)} messages for {len(steps)} steps, "
            f"{len(np.setdiff1d(steps, odom))} steps without one")
    print(f"soak: {len(steps)} steps, one odometry message per quadcopter each; /clock "
          f"{len(clock)} messages ({len(clock) - len(steps)} sent again by a slow step)")


def check_slots(bag: Path, mission: Mission, duration: float) -> None:
    """Every quadcopter within the tolerance of its slot at the end of every hover."""
    data = load_run(bag, {Stream.STATUS, Stream.STATION})
    worst = 0.0
    for formation in mission.formations:
        hovers = [leg.end_time for leg in formation.legs
                  if leg.phase == Phase.HOVER and leg.end_time < duration]
        assert len(hovers) >= 2, "the soak is shorter than two loops"
        for agent in formation.agent_ids:
            status = data.quads[agent].status
            at = data.mission_time(formation.id, status.t)
            error = np.linalg.norm(status.formation_error, axis=1)
            for end in hovers:
                last = np.flatnonzero((at < end) & (at >= end - 1.0))
                assert len(last), f"quad{agent}: no status in the second before t = {end:.1f} s"
                assert status.phase[last[-1]] == Phase.HOVER, (agent, end)
                assert error[last[-1]] < SLOT_TOLERANCE, (
                    f"quad{agent} {error[last[-1]]:.3f} m from its slot at the end of the "
                    f"hover at t = {end:.1f} s")
                worst = max(worst, float(error[last[-1]]))
        print(f"soak: formation {formation.id}, hovers ending at "
              f"{', '.join(f'{end:.1f}' for end in hovers)} s: every quadcopter in its slot")
    print(f"soak: largest formation error at the end of a hover {worst:.4f} m")


@pytest.mark.skipif(SOAK_ENV is None, reason="the soak is opt-in, beyond CI's budget on 2 "
                    "cores: make test-soak (10 sim minutes), QF_SOAK=1 (2 hours)")
def test_a_soak_keeps_memory_descriptors_messages_and_slots_steady(
        tmp_path: Path, record_property: Callable[[str, object], None]) -> None:
    mission = load_mission(MISSION)
    duration = 60.0 * MINUTES
    warm = warm_up_end(mission)
    assert duration > warm + 60.0, f"QF_SOAK_MINUTES={MINUTES:g} leaves nothing after warm-up"
    run, samples, procs, wall = fly_sampled(duration, tmp_path)
    report = (f"soak: {duration:g} s of sim time in {wall:.0f} s of wall time, real-time "
              f"factor {duration / wall:.3f} (start-up and join of the bag included), "
              f"{len(samples)} samples")
    print(f"\n{report}")
    record_property(SUMMARY_PROPERTY, report)
    bags = [p for p in tmp_path.iterdir() if (p / "summary.json").is_file()]
    # run_mission judges the slots at the end, which a soak cut mid-loop need not meet;
    # the soak judges them at the end of every hover instead (check_slots)
    assert bags and (run.returncode == 0 or run.stdout.rstrip().endswith(
        "not within 1 m of the slot at the end: quad1, quad2, quad3, quad4, quad5, quad6, "
        "quad7")), run.stdout[-3000:]
    (tmp_path / "soak_samples.json").write_text(json.dumps(
        {"names": procs.names, "samples": [
            {"sim": sim, "rss": snap.rss_bytes, "fds": snap.fds} for sim, snap in samples]}))
    check_resources(samples, warm, procs.names)
    check_messages(bags[0], mission, duration)
    check_slots(bags[0], mission, duration)
