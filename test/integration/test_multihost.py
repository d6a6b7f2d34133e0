"""Several network hosts (``tools/run_multihost.py``): namespaces, link cuts, clock skew.

The end state and the link cut run on lockstep sim time, which works across
namespaces (the clock is a DDS topic like any other), so they do not depend on
the machine's load. Clock skew needs the wall clock (lockstep is one clock for
every host), so its test checks behaviour only: every agent took the skewed
stations' commands and the skewed peer took the formation over.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from qf_bag.columns import read_columns
from qf_bringup.multihost import netns

from . import flight_data as fd
from .conftest import FlownMission, fly, long_test

REASON = netns.permitted()
pytestmark = pytest.mark.skipif(REASON is not None, reason=f"needs ip netns: {REASON}")

MISSION = "test_multihost.yaml"
STATION1, STATION2 = "formation1/ground_station", "formation2/ground_station"
FORMATION1, FORMATION2 = (1, 2, 3), (4, 5, 6, 7)
END_STATE_DURATION = "16"  # [s] mission time: the end of the track leg, errors of metres


def fly_hosts(tmp: Path, *extra: str) -> FlownMission:
    return fly(MISSION, tmp, "--hosts", "per-formation", "--layout", "per-formation", *extra,
               tool="run_multihost.py", timeout=900.0)


def no_namespaces_of(flown: FlownMission) -> None:
    """The run named its namespaces (``netns qfmh-PID-HOST``) and none is left."""
    pids = set(re.findall(rf"netns {netns.PREFIX}-(\d+)-", flown.stdout))
    assert len(pids) == 1, flown.stdout
    left = netns.ours(int(pids.pop()))
    assert left == [], f"namespaces left behind: {left}"


def final_errors(flown: FlownMission) -> dict[int, float]:
    summary = json.loads((flown.bag / "summary.json").read_text())
    return {q["agent"]: q["final_formation_error"] for q in summary["quads"]}


def stations_used(bag: Path) -> dict[int, list[str]]:
    """Per agent, the stations of the commands it used, in order, repeats dropped."""
    data = fd.run(bag)
    used: dict[int, list[str]] = {}
    for agent, quad in data.quads.items():
        order: list[str] = []
        for station in quad.status.station.tolist():
            if station and (not order or order[-1] != station):
                order.append(station)
        used[agent] = order
    return used


@long_test  # flies the mission twice: one host, then hosts
def test_per_formation_hosts_end_where_one_host_ends(tmp_path: Path) -> None:
    lockstep = ("--clock", "lockstep", "--duration", END_STATE_DURATION)
    one = fly(MISSION, tmp_path / "one", "--layout", "per-formation", *lockstep,
              timeout=900.0)
    hosts = fly_hosts(tmp_path / "hosts", *lockstep)
    # mid-flight (the end of the track leg), so not yet on the slots: exit code 1
    assert one.returncode in (0, 1) and hosts.returncode in (0, 1), (one.stderr, hosts.stderr)
    summary = json.loads((hosts.bag / "summary.json").read_text())["multihost"]
    assert set(summary["nodes"]) == {"ground", "gs1", "gs2", "f1", "f2"}
    assert summary["nodes"]["f2"]["nodes"][0] == "/formation2/quad4/plant"
    expected, found = final_errors(one), final_errors(hosts)
    assert set(found) == set(expected) == {*FORMATION1, *FORMATION2}
    for agent, error in expected.items():
        assert math.isclose(found[agent], error, abs_tol=0.02), (agent, found, expected)
    no_namespaces_of(hosts)


def test_a_station_hosts_link_cut_hands_its_formation_to_the_peer_and_back(
        tmp_path: Path) -> None:
    flown = fly_hosts(tmp_path, "--clock", "lockstep", "--link-down", "gs1@11+5")
    assert flown.returncode == 0, flown.stderr
    assert "link_down begin: host gs1" in flown.stdout
    assert "link_down end: host gs1" in flown.stdout
    used = stations_used(flown.bag)
    for agent in FORMATION1:  # the peer took over while gs1 was cut off, then handed back
        assert used[agent] == [STATION1, STATION2, STATION1], (agent, used[agent])
    for agent in FORMATION2:
        assert used[agent] == [STATION2], (agent, used[agent])
    no_namespaces_of(flown)


@long_test  # wall clock, so several minutes of a loaded 2-core machine
def test_commands_of_skewed_hosts_are_taken_and_the_skewed_peer_takes_over(
        tmp_path: Path) -> None:
    # gs2's clock 2 s behind, formation 1's computer 2 s ahead: on stamps alone
    # every command from gs2 and gs1 fell out of the 2 s replay window
    flown = fly_hosts(tmp_path, "--clock", "wall", "--duration", "24", "--clock-offset",
                      "gs2=-2", "--clock-offset", "f1=2", "--link-down", "gs1@10+8")
    assert "clock_offset_s" in (flown.bag / "summary.json").read_text()
    used = stations_used(flown.bag)
    for agent in FORMATION1:
        assert used[agent][:2] == [STATION1, STATION2], (agent, used[agent])
    for agent in FORMATION2:
        assert STATION2 in used[agent], (agent, used[agent])
    columns = read_columns(flown.bag, lambda topic, kind: (
        ("refused_out_of_window",) if kind.endswith("AgentStatus") else ())).columns
    for topic, column in columns.items():  # a few stale ones when the link came back
        refused = int(column.fields["refused_out_of_window"].max())
        assert refused < 50, (topic, refused)
    no_namespaces_of(flown)
