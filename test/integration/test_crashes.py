"""The crash matrix in one short lockstep run (``missions/test_crashes.yaml``).

quad2 flies on relays from 8 s (its uplink is cut). At 11 s the recorder is
killed and restarted at 12 s; at 16 s quad1's agent is killed and restarted at
22 s; at 25 s quad3's plant is killed for good. The run is in lockstep, so what
is asserted depends on the mission, not on the machine's load; times are
mission times [s], from the bag's header stamps (sim time).
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from .conftest import FlownMission, fly

AGENT_KILL, AGENT_RESTART = 16.0, 22.0  # [s] mission time (the mission file's faults)
RECORDER_KILL, RECORDER_RESTART_AFTER = 11.0, 1.0
PLANT_KILL = 25.0
CONTROL_TIMEOUT = 0.5  # [s] the plant's control_timeout: then its failsafe holds
ODOMETRY_TIMEOUT = 0.5  # [s] the agent's odometry_timeout
HOLD_HEIGHT = 0.5  # [m] the held quadcopter stays this close to the height it held
HOLD_DRIFT = 6.0  # [m] and drifts at most this far horizontally while it brakes
BRAKED_SPEED = 0.2  # [m/s] horizontal speed 5 s into the hold
FIRST_CONTROL = 0.05  # [N, rad/s²] |Υ| of the respawned agent's first control (bumpless: 0;
# one control lost by the recorder shows as about 0.2)


def stamp(msg: Any) -> float:
    return float(msg.header.stamp.sec) + 1e-9 * float(msg.header.stamp.nanosec)


class Flight:
    """The messages of the run needed here, read with rosbags (all of them: it must read)."""

    def __init__(self, bag: Path) -> None:
        self.by_topic: dict[str, list[Any]] = defaultdict(list)
        self.count = 0
        wanted = ("/status", "/quad1/odom", "/quad1/control", "/quad3/relay")
        with AnyReader([bag]) as reader:
            self.metadata_count = reader.message_count
            for connection, _t, raw in reader.messages():
                self.count += 1
                if connection.topic.endswith(wanted):
                    self.by_topic[connection.topic].append(
                        reader.deserialize(raw, connection.msgtype))
        station = self.by_topic["/formation1/ground_station/status"]
        flying = [m for m in station if m.phase not in ("waiting", "ready")]
        assert flying, "the station never started its mission"
        self.offset = stamp(flying[0]) - float(flying[0].mission_time)  # sim time - mission

    def t(self, msg: Any) -> float:
        """Mission time of a message [s]."""
        return stamp(msg) - self.offset

    def during(self, topic: str, start: float, end: float) -> list[Any]:
        return [m for m in self.by_topic[topic] if start <= self.t(m) < end]


@pytest.fixture(scope="module")
def crashes(tmp_path_factory: pytest.TempPathFactory) -> FlownMission:
    # per-node: the kills take one node each (a composed layout takes the process's nodes)
    return fly("test_crashes.yaml", tmp_path_factory.mktemp("crashes"), "--clock", "lockstep",
               "--layout", "per-node", "--settle", "3", timeout=900)


@pytest.fixture(scope="module")
def flight(crashes: FlownMission) -> Flight:
    return Flight(crashes.bag)


def test_the_run_survives_every_crash_and_ends_with_the_survivors_in_their_slots(
        crashes: FlownMission) -> None:
    assert crashes.returncode == 0, crashes.stderr[-3000:]
    assert "restarted but not back" not in crashes.stdout  # every restart rejoined the clock
    assert "lost to kills (not counted as arrivals): quad3" in crashes.stderr
    summary = json.loads((crashes.bag / "summary.json").read_text())
    final = {q["agent"]: q["final_formation_error"] for q in summary["quads"]}
    print(f"final formation errors: {final}")
    assert final[1] < 1.0 and final[2] < 1.0


def test_a_plant_whose_agent_died_holds_its_height_and_brakes(flight: Flight) -> None:
    odom = "/formation1/quad1/odom"
    held = flight.during(odom, AGENT_KILL + CONTROL_TIMEOUT + 0.05, AGENT_RESTART)
    assert len(held) > 500
    p = np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
                  for m in held])
    v = np.array([[m.twist.twist.linear.x, m.twist.twist.linear.y] for m in held])
    t = np.array([flight.t(m) for m in held])
    height = np.abs(p[:, 2] - p[0, 2])
    drift = np.hypot(p[:, 0] - p[0, 0], p[:, 1] - p[0, 1])
    late = np.hypot(v[:, 0], v[:, 1])[t > AGENT_KILL + CONTROL_TIMEOUT + 5.0]
    print(f"agent dead: height within {height.max():.3f} m of {p[0, 2]:.2f} m, drift "
          f"{drift.max():.2f} m, speed 5 s into the hold <= {late.max():.3f} m/s")
    assert height.max() < HOLD_HEIGHT
    assert drift.max() < HOLD_DRIFT
    assert late.max() < BRAKED_SPEED


def test_a_respawned_agent_resumes_bumplessly_and_rejoins_the_lockstep_barrier(
        crashes: FlownMission, flight: Flight) -> None:
    # by stamp: a sample resent after a late match comes later in the bag, not lost
    after = sorted(flight.during("/formation1/quad1/control", AGENT_KILL + 0.1, math.inf),
                   key=stamp)
    assert after, "the restarted agent sent no control"
    first = after[0]
    upsilon = np.array([first.thrust, first.tau_yaw, first.tau_pitch, first.tau_roll])
    print(f"respawned agent: first control at t = {flight.t(first):.2f} s, "
          f"|Y| = {np.linalg.norm(upsilon):.4f}")
    for m in after[:12]:
        print(f"  t = {flight.t(m):.2f} s: Y = {m.thrust:.3f} N, {m.tau_yaw:.3f}, "
              f"{m.tau_pitch:.3f}, {m.tau_roll:.3f} rad/s2")
    assert AGENT_RESTART <= flight.t(first) < AGENT_RESTART + 0.5  # the clock waited for it
    assert np.linalg.norm(upsilon) < FIRST_CONTROL
    assert "/formation1/quad1/agent: no acknowledgement" in crashes.stdout
    assert "/formation1/quad1/agent acknowledges again: taken back" in crashes.stdout


def test_the_station_and_neighbours_see_the_dead_agent(flight: Flight) -> None:
    station = "/formation1/ground_station/status"
    dead = flight.during(station, AGENT_KILL + 1.5, AGENT_RESTART)
    assert dead and all(1 in m.agents_lost for m in dead)
    assert all(len(m.agents_lost) == 0 for m in flight.during(station, 5.0, AGENT_KILL))
    back = flight.during(station, AGENT_RESTART + 5.0, math.inf)
    assert back and all(1 not in m.agents_lost for m in back)
    q2 = "/formation1/quad2/status"
    before = {m.command_source for m in flight.during(q2, 9.0, AGENT_KILL)}
    while_dead = {m.command_source for m in flight.during(q2, AGENT_KILL + 1.0, AGENT_RESTART)}
    assert before == {"relay:quad1"} and while_dead == {"relay:quad3"}


def test_a_dead_plant_leaves_its_agent_without_odometry_and_relays(flight: Flight) -> None:
    q3 = "/formation1/quad3/status"
    before = flight.during(q3, 5.0, PLANT_KILL)
    lost = flight.during(q3, PLANT_KILL + ODOMETRY_TIMEOUT + 0.2, math.inf)
    assert before and not any(m.odometry_lost for m in before)
    assert lost and all(m.odometry_lost and math.isnan(m.position.x) for m in lost)
    assert all(m.odometry_age > ODOMETRY_TIMEOUT for m in lost)
    relays = flight.during("/formation1/quad3/relay", PLANT_KILL + ODOMETRY_TIMEOUT + 0.05,
                           math.inf)
    assert relays == [], "quad3 relayed a stale position"
    q2 = "/formation1/quad2/status"
    assert {m.command_source for m in flight.during(q2, PLANT_KILL + 1.0, math.inf)} == {
        "relay:quad1"}


def test_the_restarted_recorder_writes_the_next_split_and_the_bag_reads_whole(
        crashes: FlownMission, flight: Flight) -> None:
    splits = sorted(crashes.bag.glob("*.mcap"))
    assert [s.name[-7:] for s in splits] == ["_0.mcap", "_1.mcap"]
    assert flight.count == flight.metadata_count > 0  # rosbags: every message listed
    spans = []
    for split in splits:  # Foxglove's reader: summary, index and every message
        with split.open("rb") as stream:
            reader = make_reader(stream)
            count = sum(1 for _ in reader.iter_messages())
            summary = reader.get_summary()
            assert summary is not None and summary.statistics is not None
            assert count == summary.statistics.message_count > 0
            spans.append((summary.statistics.message_start_time,
                          summary.statistics.message_end_time))
    assert spans[0][1] <= spans[1][0], f"split 1 goes back in time: {spans}"
    gap = (spans[1][0] - spans[0][1]) * 1e-9
    print(f"recorder: splits {spans}, {gap:.2f} s of sim time not recorded")
    assert gap < RECORDER_RESTART_AFTER + 0.5  # the clock held for the restarted recorder
    odom = [flight.t(m) for m in flight.by_topic["/formation1/quad1/odom"]]
    assert min(odom) < RECORDER_KILL and max(odom) > PLANT_KILL
