"""Behaviour of a station's formation commander: mission clock, legs and altitude guard.

The plan: join 10 s at (0, 0, 10), then track to (30, 40, 10) at a constant 5 m/s (10 s,
``feedforward: false``: the paper's law, no speed ramps), then done. One agent at
offset zero, so the footprint is the VL point and its z extent is 0.
With a peer at altitude p, a separation s = min_altitude_separation + margin and
overlapping footprints, the forbidden band is (p - s, p + s). Tolerance 1e-9 (m, s).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose

from qf_core.vocabulary import Phase
from qf_ground_station.commander import FormationCommander
from qf_mission import FormationPlan, parse_mission
from qf_mission.separation import Footprint

TOL = 1e-9
SEPARATION = 5.0  # min_altitude_separation [m]
YAW = 0.25  # [rad]
FAR_AWAY = Footprint(((1000.0, 1000.0),), 0.0)


def plan(offsets: list[list[float]] | None = None) -> FormationPlan:
    agents: list[dict[str, Any]] = [
        {"id": k + 1, "offset": offset, "initial_position": [float(3 * k), 0.0, 0.0]}
        for k, offset in enumerate(offsets or [[0.0, 0.0, 0.0]])]
    data = {
        "mission": {"name": "cmd", "min_separation": 1.0,
                    "min_altitude_separation": SEPARATION, "footprint_margin": 0.0,
                    "max_speed": 6.0},
        "formations": [{
            "id": 1, "scheme": "servo", "mass": 2.0, "agents": agents, "feedforward": False,
            "plan": {"start": [0, 0, 10], "yaw": YAW, "legs": [
                {"phase": "join", "duration": 10},
                {"phase": "track", "to": [30, 40, 10], "speed": 5.0}]},
        }],
    }
    return parse_mission(data).formation(1)


def commander(offsets: list[list[float]] | None = None, margin: float = 0.0,
              ) -> FormationCommander:
    return FormationCommander(plan(offsets), SEPARATION, margin)


# -- mission clock ------------------------------------------------------------------

def test_not_started_commander_has_mission_time_zero():
    c = commander()
    assert not c.started
    assert c.mission_time(123.0) == 0.0


def test_mission_clock_counts_from_the_start_on_the_node_clock():
    c = commander()
    c.start(100.0)
    assert c.started and c.epoch == 100.0
    assert c.mission_time(104.5) == pytest.approx(4.5, abs=TOL)
    assert c.mission_time(99.0) == 0.0  # before the epoch: clamped to 0


def test_takeover_continues_from_the_reported_mission_time():
    c = commander()
    c.start(50.0, mission_time=12.0)
    assert c.mission_time(53.0) == pytest.approx(15.0, abs=TOL)
    c.start(60.0, mission_time=-3.0)  # a negative mission time counts as 0
    assert c.mission_time(61.0) == pytest.approx(1.0, abs=TOL)


def test_stop_ends_the_clock_until_the_next_start():
    c = commander()
    c.start(0.0)
    c.stop()
    assert not c.started and c.mission_time(5.0) == 0.0


# -- virtual-leader commands --------------------------------------------------------

@pytest.mark.parametrize("mission_time, position, phase", [
    (0.0, (0.0, 0.0, 10.0), Phase.JOIN),
    (5.0, (0.0, 0.0, 10.0), Phase.JOIN),
    (10.0, (0.0, 0.0, 10.0), Phase.TRACK),  # the boundary belongs to the leg that starts
    (14.0, (12.0, 16.0, 10.0), Phase.TRACK),  # 4 s at 5 m/s along (3, 4)/5
    (20.0, (30.0, 40.0, 10.0), Phase.DONE),
    (25.0, (30.0, 40.0, 10.0), Phase.DONE),
])
def test_command_follows_the_plan_on_the_given_clock(mission_time, position, phase):
    c = commander()
    c.start(1000.0)
    cmd = c.command(1000.0 + mission_time, None, None)
    assert cmd.mission_time == pytest.approx(mission_time, abs=TOL)
    assert_allclose(cmd.position, position, atol=TOL)
    assert (cmd.yaw, cmd.phase, cmd.altitude_held) == (YAW, phase, False)
    assert c.last is cmd


def test_without_a_peer_report_the_planned_altitude_is_commanded():
    c = commander()
    c.start(0.0)
    cmd = c.command(14.0, None, None)
    assert cmd.position[2] == pytest.approx(10.0, abs=TOL)
    assert not cmd.altitude_held and "no report" in cmd.reason


def test_altitude_is_the_planned_one_before_the_first_command_then_the_commanded_one():
    c = commander()
    c.start(0.0)
    assert c.altitude(5.0) == pytest.approx(10.0, abs=TOL)
    c.command(5.0, 12.0, None)  # guarded down to 12 - 5 = 7 m
    assert c.altitude(6.0) == pytest.approx(7.0, abs=TOL)


# -- altitude guard -----------------------------------------------------------------

def test_too_close_to_the_peer_moves_to_the_edge_of_the_band_and_holds_it():
    c = commander()
    c.start(0.0)
    first = c.command(14.0, 12.0, None)  # unknown peer footprint: treated as overlapping
    assert first.position[2] == pytest.approx(12.0 - SEPARATION, abs=TOL)  # below: 10 < 12
    assert first.altitude_held
    second = c.command(15.0, 12.0, None)
    assert second.position[2] == pytest.approx(12.0 - SEPARATION, abs=TOL)
    assert second.altitude_held and "holding" in second.reason
    # horizontal motion is never held: 5 s along (3, 4) at 5 m/s
    assert_allclose(second.position[:2], (15.0, 20.0), atol=TOL)


def test_margin_widens_the_band():
    c = commander()
    c.start(0.0)
    cmd = c.command(5.0, 12.0, None, margin=1.0)
    assert cmd.position[2] == pytest.approx(12.0 - SEPARATION - 1.0, abs=TOL)


@pytest.mark.parametrize("prefer_above, altitude", [(True, 10.0 + SEPARATION),
                                                     (False, 10.0 - SEPARATION)])
def test_level_with_the_peer_takes_the_preferred_side(prefer_above, altitude):
    c = commander()
    c.start(0.0)
    cmd = c.command(5.0, 10.0, None, prefer_above=prefer_above)
    assert cmd.position[2] == pytest.approx(altitude, abs=TOL)


def test_peer_with_a_footprint_far_away_does_not_hold_the_altitude():
    c = commander()
    c.start(0.0)
    cmd = c.command(5.0, 10.0, FAR_AWAY)
    assert cmd.position[2] == pytest.approx(10.0, abs=TOL)
    assert not cmd.altitude_held


def test_back_on_the_plan_once_the_peer_is_clear():
    c = commander()
    c.start(0.0)
    assert c.command(5.0, 12.0, None).altitude_held
    cmd = c.command(6.0, 30.0, None)  # the peer climbed: 10 m is 20 m below it
    assert cmd.position[2] == pytest.approx(10.0, abs=TOL) and not cmd.altitude_held


# -- footprints ---------------------------------------------------------------------

def test_planned_footprint_is_the_slot_hull_at_the_planned_vl_position():
    c = commander(offsets=[[0.0, 0.0, 0.0], [2.0, 0.0, -1.0]])
    fp = c.planned_footprint(14.0)  # VL at (12, 16, 10)
    assert sorted(fp.hull) == [(12.0, 16.0), (14.0, 16.0)]
    assert (fp.z_low, fp.z_high, fp.margin) == (-1.0, 0.0, 0.0)
    assert c.planned_footprint(-1.0) == c.footprint(np.array([0.0, 0.0, 10.0]))


# -- an operator's hold and land ------------------------------------------------------

def held_on_the_track_leg() -> tuple[FormationCommander, Any]:
    """A commander held at mission time 12 s (on the track leg, 5 m/s), and its last
    command before the hold."""
    c = commander()
    c.start(now=100.0)
    before = c.command(112.0, None, None)
    c.hold_here(Phase.HOLD, 112.0)
    return c, before


def test_hold_stops_the_leader_at_rest_where_it_was_and_stops_the_mission_clock():
    c, before = held_on_the_track_leg()
    later = c.command(130.0, None, None)
    assert later.phase == Phase.HOLD
    assert_allclose(later.position, before.position, atol=TOL)
    assert later.yaw == pytest.approx(YAW, abs=TOL)
    assert_allclose(later.velocity, np.zeros(3), atol=TOL)
    assert c.mission_time(130.0) == pytest.approx(12.0, abs=TOL)


def test_land_after_a_hold_runs_the_mission_clock_on_from_the_held_time():
    c, _ = held_on_the_track_leg()
    held = c.command(130.0, None, None)
    c.hold_here(Phase.LAND, 130.0)
    landing = c.command(131.0, None, None)
    assert landing.phase == Phase.LAND
    assert_allclose(landing.position, held.position, atol=TOL)
    assert c.mission_time(131.0) == pytest.approx(13.0, abs=TOL)


def test_a_held_formation_taken_over_is_held_at_the_plan_of_its_reported_time():
    held = commander()
    held.start(now=0.0)
    held.command(12.0, None, None)
    held.hold_here(Phase.HOLD, 12.0)
    report = held.command(20.0, None, None)
    other = commander()
    other.start(now=50.0, mission_time=12.0)
    position, yaw = other.held_where(12.0, float(report.position[2]))
    other.hold_at(Phase.HOLD, 12.0, position, yaw, 50.0)
    assert_allclose(other.command(60.0, None, None).position, report.position, atol=TOL)
