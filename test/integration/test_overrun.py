"""A wall-clock run on a starved machine: one core, shared with a CPU hog.

``run_mission.py --clock wall --layout per-formation`` flies
``test_formation1_short.yaml`` pinned to one core (``taskset``) next to a Python
busy loop pinned to the same core, so its 100 Hz loops get what the scheduler leaves
them, and the machine's other load (other tests, helper processes) comes on top.
Whatever rate that leaves, flying must stay safe: every quadcopter ends in its slot
or on the ground (an agent below the rate its design is stable at says ``overrun``,
holds where it is, then lands; one still on the ground does not take off), none
tumbles (body rates below 10 rad/s throughout, from the recorded odometry), no two
come closer than the mission's separation, and an overrun that happened is named by
the summary.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import yaml

from qf_analysis.loading import SUMMARY_STREAMS, load_run
from qf_bag.columns import read_columns
from qf_core.vocabulary import AgentMode

from .conftest import ROOT, bag_folder, free_domain_id

MISSION = ROOT / "missions" / "test_formation1_short.yaml"
MAX_BODY_RATE = 10.0  # [rad/s] a tumbling vehicle spins far faster (> 100 rad/s seen)
TOLERANCE = 1.0  # [m] run_mission's --tolerance: in its slot
GROUND = 0.05  # [m; world z] on the ground (the agent's landed height)
TIMEOUT = 240.0  # [s; wall] for the whole run (about 60 s on the 2-core machine)
CORE = min(os.sched_getaffinity(0))  # the one core of the run and of the hog
ODOM = re.compile(r"^/formation\d+/quad(\d+)/odom$")
_ODOM_FIELDS = ("header.stamp.sec", "header.stamp.nanosec", "twist.twist.angular.x",
                "twist.twist.angular.y", "twist.twist.angular.z", "pose.pose.position.x",
                "pose.pose.position.y", "pose.pose.position.z")


@pytest.fixture
def hog() -> Iterator[None]:
    """A busy loop on :data:`CORE` for the length of the test."""
    busy = subprocess.Popen(["taskset", "-c", str(CORE), sys.executable, "-c",
                             "while True: pass"])
    try:
        yield
    finally:
        busy.kill()
        busy.wait()


def odometry(bag: Path) -> dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per quadcopter: stamps [s], body rates |ω| [rad/s] and positions [m; world] (N, 3)."""
    read = read_columns(bag, lambda topic, _: _ODOM_FIELDS if ODOM.match(topic) else ())
    out = {}
    for topic, cols in read.columns.items():
        f = cols.fields
        t = f["header.stamp.sec"].astype(float) + f["header.stamp.nanosec"].astype(float) * 1e-9
        rate = np.sqrt(sum(f[name].astype(float) ** 2 for name in _ODOM_FIELDS[2:5]))
        position = np.column_stack([f[name].astype(float) for name in _ODOM_FIELDS[5:]])
        order = np.argsort(t, kind="stable")
        match = ODOM.match(topic)
        assert match is not None
        out[int(match.group(1))] = (t[order], rate[order], position[order])
    return out


def least_distance(tracks: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]) -> float:
    """The least distance between two quadcopters [m], their odometry interpolated onto a
    common 50 Hz grid over the time all of them were recorded."""
    start = max(t[0] for t, _, _ in tracks.values())
    end = min(t[-1] for t, _, _ in tracks.values())
    grid = np.arange(start, end, 0.02)
    at = {a: np.column_stack([np.interp(grid, t, p[:, i]) for i in range(3)])
          for a, (t, _, p) in tracks.items()}
    agents = sorted(at)
    return min(float(np.min(np.linalg.norm(at[a] - at[b], axis=1)))
               for k, a in enumerate(agents) for b in agents[k + 1:])


def test_a_starved_wall_clock_run_ends_every_quadcopter_in_its_slot_or_landed_upright(
        tmp_path: Path, hog: None) -> None:
    tmp_path = bag_folder("overrun", tmp_path)  # kept for docs/faults.md when asked
    env = dict(os.environ, ROS_DOMAIN_ID=str(free_domain_id()),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    result = subprocess.run(
        ["taskset", "-c", str(CORE), sys.executable, str(ROOT / "tools" / "run_mission.py"),
         "--mission", str(MISSION), "--bag-dir", str(tmp_path), "--quiet", "--clock", "wall",
         "--layout", "per-formation"],
        capture_output=True, text=True, timeout=TIMEOUT, env=env, cwd=ROOT)
    output = f"stdout:\n{result.stdout[-4000:]}\nstderr:\n{result.stderr[-3000:]}"
    print(output)
    bags = sorted(p for p in tmp_path.iterdir() if (p / "summary.json").is_file())
    assert result.returncode in (0, 1) and bags, output  # 1: a quadcopter landed
    bag = bags[-1]
    summary = json.loads((bag / "summary.json").read_text())
    assert summary["clock"] == "wall" and summary["clock_requested"] == "wall"
    quads = {q["agent"]: q for q in summary["quads"]}
    tracks = odometry(bag)
    assert sorted(quads) == sorted(tracks) == [1, 2, 3], output
    for agent, q in quads.items():
        in_slot = q["final_formation_error"] <= TOLERANCE
        on_ground = tracks[agent][2][-1, 2] <= GROUND  # landed, or never took off
        assert in_slot or (on_ground and q["final_mode"] in (AgentMode.LANDED,
                                                             AgentMode.OVERRUN)), (
            f"quad{agent} ended {q['final_mode']} {q['final_formation_error']:.2f} m from its "
            f"slot at {tracks[agent][2][-1, 2]:.2f} m up\n{output}")
        assert float(np.max(tracks[agent][1])) < MAX_BODY_RATE, f"quad{agent} tumbled\n{output}"
    separation = yaml.safe_load(MISSION.read_text())["mission"]["min_separation"]
    assert least_distance(tracks) > separation

    statuses = load_run(bag, SUMMARY_STREAMS).quads
    for agent, q in quads.items():
        said = bool(np.any(statuses[agent].status.mode == AgentMode.OVERRUN))
        assert said == (q["overrun_seconds"] > 0.0), f"quad{agent}\n{output}"
        assert said == math.isfinite(q["first_overrun_s"])
        assert said == (f"OVERRUN quad{agent}:" in result.stdout), output
        assert q["min_stable_rate_hz"] == pytest.approx(17.2, abs=1.0)
