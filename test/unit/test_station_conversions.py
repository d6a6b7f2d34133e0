"""Round trips through qf_ground_station.conversions: message -> core types -> message."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from std_srvs.srv import Trigger
from unique_identifier_msgs.msg import UUID
from visualization_msgs.msg import Marker

from qf_core.frames import euler_from_quaternion
from qf_core.vocabulary import Phase, StationAction, StationPhase
from qf_ground_station import conversions as cv
from qf_ground_station.commander import VirtualLeaderCommandPlan
from qf_ground_station.coordination import StationReport
from qf_ground_station.formation_changes import MembershipRequest
from qf_ground_station.goal_runner import GoalOutcome, GoalProgress, GoalRequest
from qf_interfaces.action import FollowPath, GoTo, Land, Takeoff
from qf_interfaces.msg import AgentStatus
from qf_interfaces.srv import Membership, Reconfigure
from qf_mission import load_mission
from qf_mission.reshape import TransitionCheck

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


def test_an_agent_status_gives_its_quadcopter_formation_position_and_mode() -> None:
    msg = AgentStatus(agent=3, formation=1, mode="landed",
                      position=Point(x=1.0, y=-2.0, z=math.nan))
    agent, formation, position, mode = cv.agent_heard(msg)
    assert (agent, formation, position[:2], mode) == (3, 1, (1.0, -2.0), "landed")
    assert math.isnan(position[2])  # no odometry yet: NaN, for the core to take as such


def test_a_parameter_change_is_taken_or_refused_with_its_reason() -> None:
    assert cv.parameters_answer().successful
    refused = cv.parameters_answer("cut_uplinks: unknown agents [9]; known [1, 2]")
    assert not refused.successful and refused.reason.startswith("cut_uplinks: unknown")


def test_a_membership_request_and_the_answers_carry_every_field() -> None:
    request = Membership.Request(agent=4, action="add", offset=Point(x=1.0, y=2.0, z=0.0),
                                 start=Point(x=-3.0, y=4.0, z=0.5))
    assert cv.membership_request(request) == MembershipRequest(4, "add", (1.0, 2.0, 0.0),
                                                               (-3.0, 4.0, 0.5))
    check = TransitionCheck(False, "formation 1 has not started")
    for response in (Membership.Response(), Reconfigure.Response()):
        answer = cv.change_answer(response, check)
        assert answer is response and (answer.accepted, answer.reason) == (False, check.reason)
    trigger = cv.trigger_answer(Trigger.Response(), TransitionCheck(True, "holding"))
    assert (trigger.success, trigger.message) == (True, "holding")


@pytest.mark.parametrize(("action", "goal", "expected"), [
    (StationAction.TAKEOFF, Takeoff.Goal(height=8.0, duration=5.0),
     GoalRequest(StationAction.TAKEOFF, height=8.0, duration=5.0)),
    (StationAction.GO_TO, GoTo.Goal(position=Point(x=1.0, y=2.0, z=9.0), yaw=0.5, speed=2.0),
     GoalRequest(StationAction.GO_TO, waypoints=((1.0, 2.0, 9.0),), yaw=0.5, speed=2.0)),
    (StationAction.FOLLOW_PATH, FollowPath.Goal(waypoints=[Point(x=1.0), Point(y=3.0)],
                                                speed=1.5),
     GoalRequest(StationAction.FOLLOW_PATH, waypoints=((1.0, 0.0, 0.0), (0.0, 3.0, 0.0)),
                 speed=1.5)),
    (StationAction.LAND, Land.Goal(), GoalRequest(StationAction.LAND)),
])
def test_a_goal_message_is_what_the_core_asks(action: StationAction, goal: object,
                                              expected: GoalRequest) -> None:
    assert isinstance(goal, cv.ACTION_TYPES[action].Goal)
    assert cv.goal_request(action, goal) == expected


def test_feedback_and_result_carry_the_progress_and_the_key_is_the_goal_uuid() -> None:
    progress = GoalProgress(np.array([1.0, 2.0, 9.0]), 4.5, 0.25, 31.0,
                            GoalOutcome.SUCCEEDED, "reached (1, 2, 9)")
    feedback = cv.goal_feedback(StationAction.GO_TO, progress)
    assert isinstance(feedback, GoTo.Feedback)
    assert (feedback.leader_position.z, feedback.distance_left, feedback.formation_rms_error,
            feedback.mission_time) == (9.0, 4.5, 0.25, 31.0)
    result = cv.goal_result(StationAction.TAKEOFF, GoalOutcome.SUCCEEDED, progress)
    assert isinstance(result, Takeoff.Result)
    assert (result.success, result.message, result.position.x) == (True, progress.message, 1.0)
    assert not cv.goal_result(StationAction.LAND, GoalOutcome.CANCELED, progress).success
    assert cv.goal_key(UUID(uuid=list(range(16)))) == bytes(range(16))
