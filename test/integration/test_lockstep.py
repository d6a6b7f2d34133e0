"""Lockstep sim time (``run_mission.py --clock lockstep``) in real graphs.

A lockstep run's trajectories depend on the mission only: not on the run, the
process layout or the machine's load. A dead participant costs the run one
``--lockstep-timeout`` and never stalls it. The benchmark test prints the
real-time factors (not asserted). The killed-station run is opt-in (``QF_LONG=1``).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from qf_analysis.loading import load_run
from qf_bag.columns import read_columns

from .conftest import ROOT, FlownMission, fly, long_test

SHORT = "test_formation1_short.yaml"
SHORT_DURATION = "4"  # [s] of mission time
SAME = 1e-9  # [m] lockstep positions agree to rounding


def odometry(bag: Path) -> dict[str, dict[int, np.ndarray]]:
    """Odometry topic -> header stamp [ns] -> position [m; world]."""
    fields = ("header.stamp.sec", "header.stamp.nanosec", "pose.pose.position.x",
              "pose.pose.position.y", "pose.pose.position.z")
    read = read_columns(bag, lambda topic, _t: fields if topic.endswith("/odom") else ())
    out: dict[str, dict[int, np.ndarray]] = {}
    for topic, cols in read.columns.items():
        f = cols.fields
        ns = f["header.stamp.sec"].astype(np.int64) * 10**9 + f["header.stamp.nanosec"]
        xyz = np.column_stack([f[n].astype(float) for n in fields[2:]])
        out[topic] = {int(t): p for t, p in zip(ns, xyz)}
    return out


def largest_difference(a: FlownMission, b: FlownMission) -> tuple[float, int]:
    """Largest position difference [m] at the stamps both runs have, and how many."""
    oa, ob = odometry(a.bag), odometry(b.bag)
    assert set(oa) == set(ob) and oa
    worst, common = 0.0, 0
    for topic in oa:
        stamps = sorted(set(oa[topic]) & set(ob[topic]))
        common += len(stamps)
        for t in stamps:
            worst = max(worst, float(np.max(np.abs(oa[topic][t] - ob[topic][t]))))
    return worst, common


def produced_messages(bag: Path) -> dict[str, list[bytes]]:
    """Odometry and control topic -> every recorded message's bytes, in stamp order."""
    from mcap.reader import make_reader

    out: dict[str, list[tuple[int, bytes]]] = {}
    for split in sorted(bag.glob("*.mcap")):
        with split.open("rb") as stream:
            for _, channel, message in make_reader(stream).iter_messages():
                if channel.topic.endswith(("/odom", "/control")):
                    out.setdefault(channel.topic, []).append((stamp_of(message.data),
                                                              message.data))
    return {topic: [data for _, data in sorted(items)] for topic, items in out.items()}


def stamp_of(data: bytes) -> int:
    """``header.stamp`` [ns] of a message's CDR (the header's stamp follows the 4-byte
    encapsulation header)."""
    return (int.from_bytes(data[4:8], "little") * 10**9
            + int.from_bytes(data[8:12], "little"))


def summary(run: FlownMission) -> dict[str, object]:
    data: dict[str, object] = json.loads((run.bag / "summary.json").read_text())
    return data


def fly_short(tmp: Path, *extra: str) -> FlownMission:
    run = fly(SHORT, tmp, "--clock", "lockstep", "--layout", "per-node",
              "--duration", SHORT_DURATION, *extra, timeout=400)
    assert (run.bag / "summary.json").is_file(), run.stderr[-2000:]
    return run


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> FlownMission:
    return fly_short(tmp_path_factory.mktemp("lockstep_a"))


def test_a_lockstep_run_records_its_clock_and_every_control_period(
        reference: FlownMission) -> None:
    data = summary(reference)
    assert data["clock"] == "lockstep" and data["layout"] == "per-node"
    assert float(data["real_time_factor"]) > 0  # type: ignore[arg-type]
    for quad in data["quads"]:  # type: ignore[attr-defined]
        assert quad["control_rate_hz"] == pytest.approx(100.0, abs=1e-6)
        assert quad["missed_control_periods"] == 0
    # every odometry stamp is a whole step: sim time is exact
    for stamps in odometry(reference.bag).values():
        assert all(t % 10_000_000 == 0 for t in stamps)


def test_the_same_mission_flown_twice_gives_identical_trajectories(
        reference: FlownMission, tmp_path: Path) -> None:
    again = fly_short(tmp_path)
    worst, common = largest_difference(reference, again)
    assert common > 500
    assert worst <= SAME


def test_per_formation_and_per_node_layouts_give_identical_trajectories(
        reference: FlownMission, tmp_path: Path) -> None:
    composed = fly_short(tmp_path, "--layout", "per-formation")
    assert summary(composed)["layout"] == "per-formation"
    worst, common = largest_difference(reference, composed)
    assert common > 500
    assert worst <= SAME
    # per-node: the recorder took every message over DDS; per-formation: each container
    # handed them over in the process and recorded them itself. The same bytes, none lost.
    separate, produced = produced_messages(reference.bag), produced_messages(composed.bag)
    assert set(separate) == set(produced) and len(separate) == 6
    for topic, messages in separate.items():
        assert len(messages) >= int(float(SHORT_DURATION) / 0.01), topic
        assert produced[topic] == messages, topic
    for topic, messages in produced.items():  # one per step, none missing
        if topic.endswith("/odom"):
            assert np.all(np.diff([stamp_of(m) for m in messages]) == 10_000_000), topic


def test_a_cpu_hog_beside_the_run_does_not_change_the_trajectories(
        reference: FlownMission, tmp_path: Path) -> None:
    hog = subprocess.Popen([sys.executable, "-c",
                            "import time\nend = time.monotonic() + 300\n"
                            "while time.monotonic() < end: pass"])
    try:
        loaded = fly_short(tmp_path)
    finally:
        hog.kill()
        hog.wait()
    worst, common = largest_difference(reference, loaded)
    assert common > 500
    assert worst <= SAME


@long_test  # the crash tests cover a killed station in make test
def test_a_killed_station_does_not_stall_the_run_and_its_peer_takes_over(
        tmp_path: Path) -> None:
    text = (ROOT / "missions" / "test_two_formations.yaml").read_text()
    mission = tmp_path / "lockstep_station_kill.yaml"
    mission.write_text(text.replace("name: test_two_formations", "name: lockstep_station_kill")
                       .rstrip() + "\nfaults:\n  - {at: 2, kind: stop_station, formation: 1}\n")
    run = fly(str(mission), tmp_path, "--clock", "lockstep", "--duration", "8",
              "--lockstep-timeout", "1", timeout=500)
    assert "/formation1/ground_station: no acknowledgement" in run.stdout, run.stdout[-3000:]
    data = load_run(run.bag)
    for agent in (1, 2, 3):
        stations = set(data.quads[agent].status.station.tolist())
        assert "formation2/ground_station" in stations, stations
    assert summary(run)["clock"] == "lockstep"
