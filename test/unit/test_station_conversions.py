"""Round trips through qf_ground_station.conversions: message -> core types -> message."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from builtin_interfaces.msg import Time
from visualization_msgs.msg import Marker

from qf_core.frames import euler_from_quaternion
from qf_core.vocabulary import Phase, StationPhase
from qf_ground_station import conversions as cv
from qf_ground_station.commander import VirtualLeaderCommandPlan
from qf_ground_station.coordination import StationReport
from qf_mission import load_mission

ROOT = Path(__file__).resolve().parents[2]
STAMP = Time(sec=40, nanosec=500_000_000)


def report(**changes: object) -> StationReport:
    fields: dict[str, object] = dict(
        station="formation2/ground_station", formation=2, covering=(1, 2),
        covering_mission_time=(31.5, 30.0), covering_altitude=(16.0, 6.0), phase=Phase.TRACK,
        mission_time=30.0, commanded_altitude=6.0, altitude_hold=True,
        note="commanding formation 2; covering formation 1")
    fields.update(changes)
    return StationReport(**fields)  # type: ignore[arg-type]


def plan() -> VirtualLeaderCommandPlan:
    return VirtualLeaderCommandPlan(12.5, np.array([3.0, -4.0, 16.0]), 0.4, "track", False, "")


def test_heartbeat_round_trip_keeps_every_field() -> None:
    original = report()
    msg = cv.status_message(original, STAMP)
    assert msg.header.frame_id == "world" and msg.header.stamp == STAMP
    assert list(msg.covering) == [1, 2] and msg.phase == "track"
    assert cv.station_report(msg) == original


def test_heartbeat_of_a_waiting_station_covers_nothing() -> None:
    original = report(covering=(), covering_mission_time=(), covering_altitude=(),
                      phase=StationPhase.WAITING, altitude_hold=False)
    back = cv.station_report(cv.status_message(original, STAMP))
    assert back == original and back.phase == "waiting"


def test_peer_status_of_a_heartbeat_is_what_the_arbiter_needs() -> None:
    status = cv.peer_status(cv.status_message(report(), STAMP))
    assert (status.station, status.formation, status.covering) == (
        "formation2/ground_station", 2, (1, 2))
    assert status.covered_mission_time(1) == 31.5
    assert status.stamp == 40.5


def test_command_message_carries_the_plan() -> None:
    msg = cv.command_message(plan(), 1, "formation1/ground_station", 7, STAMP)
    assert (msg.formation, msg.station, msg.seq, msg.phase) == (
        1, "formation1/ground_station", 7, "track")
    assert (msg.position.x, msg.position.y, msg.position.z, msg.yaw) == (3.0, -4.0, 16.0, 0.4)
    assert msg.mission_time == 12.5 and msg.header.frame_id == "world"


def test_virtual_leader_pose_has_the_plan_yaw() -> None:
    pose = cv.virtual_leader_pose(plan(), STAMP).pose
    o = pose.orientation
    assert (pose.position.x, pose.position.z) == (3.0, 16.0)
    assert math.isclose(euler_from_quaternion(o.x, o.y, o.z, o.w)[0], 0.4)


def test_markers_show_slots_quadcopters_and_links_of_the_formation() -> None:
    formation = load_mission(ROOT / "missions" / "test_short.yaml").formation(1)
    positions = {1: (1.0, 2.0, 3.0), 2: (4.0, 5.0, 6.0), 5: (9.0, 9.0, 9.0)}
    markers = cv.formation_markers(formation, plan(), positions, STAMP).markers
    kinds = [m.type for m in markers]
    assert kinds == [Marker.CUBE, Marker.SPHERE_LIST, Marker.SPHERE_LIST, Marker.LINE_LIST,
                     Marker.TEXT_VIEW_FACING]
    slots, quads, links = markers[1].points, markers[2].points, markers[3].points
    assert (slots[0].x, slots[0].y, slots[0].z) == (-7.0, -4.0, 16.0)  # VL + (-10, 0, 0)
    assert len(quads) == 2  # quad5 is not of formation 1
    assert len(links) == 4  # 1 <-> 2 both ways, as two segments each
    assert markers[4].text == "formation1 track"
