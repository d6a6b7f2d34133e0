"""qf_client's pure parts: endings and their exceptions, checked requests, the graph, the clock.

No graph here: messages are built and read, nothing is sent (the client against real
servers: ``test_qf_client_station.py``).
"""

from __future__ import annotations

import math

import pytest
from action_msgs.msg import GoalStatus

from qf_client import conversions
from qf_client.errors import ClientError, GoalAborted, GoalPreempted, GoalRefused, settle
from qf_client.graph import Heartbeat, formations_seen, missing_line, ready, status_formation
from qf_client.outcome import Ending, Outcome, aborted_ending, refusal_reason
from qf_client.requests import path, point3, reshape_request
from qf_client.run_clock import clock_from_env
from qf_core.names import SCRIPT_CLOCK_ENV, station_status_topic
from qf_core.vocabulary import RunClock, SlotShape, StationPhase
from qf_interfaces.action import GoTo


@pytest.mark.parametrize(("message", "ending"), [
    ("refused: speed 9 m/s above max_speed", Ending.REFUSED),
    ("preempted by a newer goal", Ending.PREEMPTED),
    ("station lost its agents", Ending.ABORTED),
    ("", Ending.ABORTED),
])
def test_an_aborted_goal_is_named_by_how_its_message_starts(message: str, ending: Ending
                                                            ) -> None:
    assert aborted_ending(message) == ending


def test_the_refusal_reason_is_the_message_without_its_prefix() -> None:
    assert refusal_reason("refused: below the ground at t = 3 s") == "below the ground at t = 3 s"
    assert refusal_reason("spacing too small") == "spacing too small"  # a service's reason
    assert refusal_reason("refused: ") == "no reason given"


def test_settle_returns_successes_and_cancels_and_raises_the_rest() -> None:
    for ending in (Ending.SUCCEEDED, Ending.CANCELED):
        assert settle("formation 1 go_to", Outcome(ending, "x")).ending == ending
    with pytest.raises(GoalRefused, match="^formation 2 takeoff refused: too close$") as refused:
        settle("formation 2 takeoff", Outcome(Ending.REFUSED, "refused: too close"))
    assert refused.value.reason == "too close"
    with pytest.raises(GoalPreempted, match="formation 1 go_to: preempted by go_to"):
        settle("formation 1 go_to", Outcome(Ending.PREEMPTED, "preempted by go_to"))
    with pytest.raises(GoalAborted, match="formation 1 land: aborted") as aborted:
        settle("formation 1 land", Outcome(Ending.ABORTED))
    assert not isinstance(aborted.value, GoalRefused)
    assert issubclass(GoalAborted, ClientError)


def _result(success: bool, message: str) -> GoTo.Result:
    result = GoTo.Result(success=success, message=message)
    result.position.x, result.position.y, result.position.z = 1.0, 2.0, 3.0
    return result


@pytest.mark.parametrize(("status", "success", "message", "ending"), [
    (GoalStatus.STATUS_SUCCEEDED, True, "reached", Ending.SUCCEEDED),
    (GoalStatus.STATUS_SUCCEEDED, False, "landed but one lost", Ending.ABORTED),
    (GoalStatus.STATUS_CANCELED, False, "cancelled: held", Ending.CANCELED),
    (GoalStatus.STATUS_ABORTED, False, "refused: geofence", Ending.REFUSED),
    (GoalStatus.STATUS_ABORTED, False, "preempted by follow_path", Ending.PREEMPTED),
])
def test_a_result_and_its_status_make_the_outcome(status: int, success: bool, message: str,
                                                  ending: Ending) -> None:
    outcome = conversions.outcome(status, _result(success, message))
    assert outcome == Outcome(ending, message, (1.0, 2.0, 3.0))


def test_goals_carry_their_arguments_in_the_interfaces_fields() -> None:
    goal = conversions.go_to_goal((1.0, -2.0, 30.0), 0.5, 3.0)
    assert (goal.position.x, goal.position.y, goal.position.z, goal.yaw, goal.speed) == (
        1.0, -2.0, 30.0, 0.5, 3.0)
    request = conversions.reconfigure_request(reshape_request("line", 8.0, None, 6.0))
    assert (request.shape, request.spacing, request.duration, list(request.offsets)) == (
        "line", 8.0, 6.0, [])


def test_points_are_three_finite_numbers() -> None:
    assert point3([1, 2, 3]) == (1.0, 2.0, 3.0)
    with pytest.raises(ValueError, match=r"go_to: expected three numbers \(x, y, z\) \[m\], "
                                         r"found \(1, 2\)"):
        point3((1, 2), "go_to")
    with pytest.raises(ValueError, match="expected finite numbers"):
        point3((0.0, math.nan, 1.0))
    with pytest.raises(ValueError, match="at least one waypoint"):
        path([])
    with pytest.raises(ValueError, match="waypoint 1"):
        path([(0, 0, 1), (0, 0)])


def test_a_reshape_names_a_shape_with_its_spacing_or_gives_offsets() -> None:
    named = reshape_request(SlotShape.LINE, 10.0, None, 8.0)
    assert (named.shape, named.spacing, named.offsets) == (SlotShape.LINE, 10.0, ())
    assert reshape_request("triangle", 20.0, None, 8.0).shape == SlotShape.TRIANGLE
    explicit = reshape_request(None, 0.0, [(-10, 0, 0), (10, 0, 0)], 5.0)
    assert (explicit.shape, explicit.offsets) == (None, ((-10.0, 0.0, 0.0), (10.0, 0.0, 0.0)))
    with pytest.raises(ValueError, match="found both"):
        reshape_request("line", 10.0, [(0, 0, 0)], 5.0)
    with pytest.raises(ValueError, match="found neither"):
        reshape_request(None, 10.0, None, 5.0)
    with pytest.raises(ValueError, match="expected a shape among triangle, .*found 'circle'"):
        reshape_request("circle", 10.0, None, 5.0)
    with pytest.raises(ValueError, match=r"reshape spacing: expected a number > 0 \[m\]"):
        reshape_request("line", 0.0, None, 5.0)
    with pytest.raises(ValueError, match=r"reshape duration: expected a number > 0 \[s\]"):
        reshape_request("line", 10.0, None, 0.0)


def test_station_heartbeat_topics_name_their_formation() -> None:
    assert status_formation(station_status_topic(12)) == 12
    for other in ("/formation1/quad1/status", "/formation1/ground_station/status/x",
                  "/formation01/ground_station/status", "/formationx/ground_station/status"):
        assert status_formation(other) is None


def test_a_formation_is_ready_once_a_station_covers_it_past_waiting() -> None:
    waiting = {1: Heartbeat(1, StationPhase.WAITING, (1,))}
    assert not ready(1, waiting)
    assert ready(1, {1: Heartbeat(1, StationPhase.READY, (1,))})
    # station 2 took formation 1 over: station 1 is gone, formation 1 is still there
    covered = {2: Heartbeat(2, "track", (2, 1))}
    assert ready(1, covered) and formations_seen((), covered) == {1, 2}
    assert not ready(1, {1: Heartbeat(1, StationPhase.STANDBY, ())})


def test_what_was_not_found_is_said_with_what_was() -> None:
    assert missing_line([3], [1, 2]) == "formation 3 (found: 1, 2)"
    assert missing_line([2, 3], []) == "formations 2, 3 (found: none)"


def test_the_run_s_clock_comes_from_its_variable_when_set() -> None:
    assert clock_from_env({}) is None
    assert clock_from_env({SCRIPT_CLOCK_ENV: "lockstep"}) == RunClock.LOCKSTEP
    assert clock_from_env({SCRIPT_CLOCK_ENV: "wall"}) == RunClock.WALL
    with pytest.raises(ValueError, match="QF_CLOCK: expected one of wall, lockstep, "
                                         "found 'auto'"):
        clock_from_env({SCRIPT_CLOCK_ENV: "auto"})
