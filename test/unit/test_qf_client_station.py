"""qf_client against real rclpy servers: a goal flown, refused, cancelled, preempted, timed out.

The station is :class:`fake_station.FakeStation` (the station's semantics, real
``ActionServer`` and services) in a private context on a private domain
(:data:`DOMAIN_ID`); the client is a :class:`qf_client.Fleet` in its own context, so two
DDS participants meet as a script and a run do. The station publishes ``/clock`` at
:data:`fake_station.SIM_RATE` times the wall clock, so the fleet finds the run's clock
by looking (no ``QF_CLOCK``), and timeouts and sleeps are in sim seconds.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest
from fake_station import MAX_SPEED, SIM_RATE, FakeStation

from qf_client import (
    Ending,
    Fleet,
    Formation,
    GoalPreempted,
    GoalRefused,
    GoalTimeout,
    NotFound,
    RunClock,
)
from qf_core.names import SCRIPT_CLOCK_ENV

DOMAIN_ID = 115
"""Private ROS domain of the test (run_mission.py picks 1-100)."""
TIMEOUT = 30.0  # [s; run clock] longest wait for a goal the station flies in well under 1 s
FAR = (0.0, 400.0, 5.0)  # [m] a goal the fake flies for 100 wall seconds at 4 m/s


@pytest.fixture(scope="module")
def station() -> Iterator[FakeStation]:
    fake = FakeStation(DOMAIN_ID)
    try:
        yield fake
    finally:
        fake.close()


@pytest.fixture(scope="module")
def fleet(station: FakeStation) -> Iterator[Fleet]:
    with pytest.MonkeyPatch.context() as patch:
        patch.delenv(SCRIPT_CLOCK_ENV, raising=False)
        with Fleet(domain_id=DOMAIN_ID, timeout=20.0, server_timeout=1.0) as found:
            yield found


@pytest.fixture
def f1(fleet: Fleet) -> Formation:
    return fleet.formation(1)


def test_the_fleet_finds_the_formation_and_the_sim_clock_from_the_graph(fleet: Fleet) -> None:
    assert fleet.formations == (1,)
    assert fleet.clock == RunClock.LOCKSTEP  # the fake publishes /clock
    with pytest.raises(NotFound, match=r"no formation 3 \(found: 1\)"):
        fleet.formation(3, timeout=0.5)


def test_sleep_counts_sim_seconds_on_a_lockstep_clock(fleet: Fleet) -> None:
    start, wall = fleet.now, time.monotonic()
    fleet.sleep(2.0)
    assert fleet.now - start >= 2.0
    assert time.monotonic() - wall < 2.0 / SIM_RATE + 0.5  # not 2 wall seconds


def test_qf_clock_says_the_clock_before_the_graph_does(station: FakeStation,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(SCRIPT_CLOCK_ENV, "wall")  # as run_mission --script sets it
    with Fleet(domain_id=DOMAIN_ID, timeout=20.0) as wall:
        assert wall.clock == RunClock.WALL  # although /clock has a publisher
        assert wall.now == pytest.approx(time.time(), abs=1.0)
        start = wall.now
        wall.sleep(0.2)
        assert wall.now - start >= 0.2


def test_a_goal_flown_to_its_end_succeeds_with_feedback_on_the_way(f1: Formation) -> None:
    handle = f1.go_to((3.0, 4.0, 5.0), speed=MAX_SPEED)
    outcome = handle.wait(timeout=TIMEOUT)
    assert outcome.ending == Ending.SUCCEEDED and outcome.succeeded
    assert outcome.message == "reached"
    assert outcome.position == pytest.approx((3.0, 4.0, 5.0))
    assert handle.done and handle.feedback is not None
    assert handle.feedback.formation_rms_error == pytest.approx(0.1)
    assert handle.feedback.distance_left >= 0.0


def test_a_refused_goal_raises_goal_refused_with_the_station_s_reason(f1: Formation) -> None:
    handle = f1.go_to((0.0, 0.0, 5.0), speed=9.0)
    with pytest.raises(GoalRefused, match="formation 1 go_to refused: speed 9 m/s") as caught:
        handle.wait(timeout=TIMEOUT)
    assert caught.value.reason.startswith("speed 9 m/s above the mission's max_speed")
    assert caught.value.outcome.ending == Ending.REFUSED


def test_a_cancelled_goal_ends_canceled_where_the_leader_was(f1: Formation) -> None:
    handle = f1.go_to(FAR, speed=MAX_SPEED)
    deadline = time.monotonic() + 5.0
    while handle.feedback is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert handle.feedback is not None and not handle.done
    handle.cancel()
    outcome = handle.wait(timeout=TIMEOUT)
    assert outcome.ending == Ending.CANCELED and not outcome.succeeded
    assert outcome.position is not None and outcome.position[1] < FAR[1]


def test_a_goal_not_ended_in_time_raises_goal_timeout_and_goes_on(f1: Formation) -> None:
    handle = f1.go_to(FAR, speed=MAX_SPEED)
    with pytest.raises(GoalTimeout, match="not ended after 0.5 s of the run's clock"):
        handle.wait(timeout=0.5)
    assert not handle.done
    handle.cancel()
    assert handle.wait(timeout=TIMEOUT).ending == Ending.CANCELED


def test_a_newer_goal_preempts_the_running_one(f1: Formation) -> None:
    first = f1.go_to(FAR, speed=MAX_SPEED)
    second = f1.go_to((0.0, 0.0, 5.0), speed=MAX_SPEED)
    with pytest.raises(GoalPreempted, match="preempted by a newer goal"):
        first.wait(timeout=TIMEOUT)
    second.cancel()
    second.wait(timeout=TIMEOUT)


def test_takeoff_and_land_are_goals_too(f1: Formation) -> None:
    climbed = f1.takeoff(2.0).wait(timeout=TIMEOUT).position
    assert climbed is not None and climbed[2] == pytest.approx(2.0)
    landed = f1.land().wait(timeout=TIMEOUT).position
    assert landed is not None and landed[2] == pytest.approx(0.0)


def test_a_reshape_refused_raises_and_an_accepted_one_waits_its_duration(
        f1: Formation, fleet: Fleet) -> None:
    with pytest.raises(GoalRefused, match="spacing 2 m below min_separation 5 m"):
        f1.reshape("line", spacing=2.0).wait(timeout=TIMEOUT)
    start = fleet.now
    handle = f1.reshape("line", spacing=10.0, duration=3.0)
    assert not handle.done
    outcome = handle.wait(timeout=TIMEOUT)
    assert outcome.ending == Ending.SUCCEEDED and outcome.message == "reshape into line"
    assert fleet.now - start >= 3.0  # [s; sim]


def test_cancelling_a_reshape_holds_the_formation(f1: Formation, station: FakeStation) -> None:
    holds = station.holds
    handle = f1.reshape("grid", spacing=10.0, duration=600.0)
    handle.cancel()
    assert handle.wait(timeout=TIMEOUT).ending == Ending.CANCELED
    assert station.holds == holds + 1


def test_hold_and_land_all_return_what_the_station_did(f1: Formation, fleet: Fleet) -> None:
    assert f1.hold().wait(timeout=TIMEOUT).message.startswith("formation 1 held at")
    assert fleet.land_all().message == "land order sent"


def test_an_action_without_a_server_raises_not_found_naming_it(f1: Formation) -> None:
    with pytest.raises(NotFound, match="/formation1/ground_station/follow_path"):
        f1.follow_path([(0.0, 0.0, 5.0)], speed=1.0)


def test_a_fleet_on_a_domain_without_a_run_names_what_it_did_not_find() -> None:
    with pytest.raises(NotFound, match=r"no formation on ROS_DOMAIN_ID=117 after 0.5 s"):
        Fleet(domain_id=DOMAIN_ID + 2, timeout=0.5)
