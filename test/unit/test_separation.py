"""Separation: footprints, minimum slot distance, altitude separation, run-time altitude guard."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from qf_mission import (
    Footprint,
    Mission,
    check_altitude_separation,
    footprint,
    footprints_overlap,
    load_mission,
    min_slot_distance,
    parse_mission,
    plan_times,
    safe_altitude,
)
from qf_mission.separation import convex_hull, footprint_distance, vertical_gap

MISSIONS = Path(__file__).resolve().parents[2] / 'missions'


def two_single_agent_formations(f2_legs: list[dict[str, Any]], f2_start: list[float],
                                feedforward: bool = True, **header: float) -> Mission:
    """Formation 1: one agent hovering at (0, 0, 20). Formation 2: one agent flying ``f2_legs``
    (with blended track legs if ``feedforward``, at constant speed otherwise)."""
    data = {
        'mission': {'name': 'sep', 'min_separation': 5.0, 'min_altitude_separation': 5.0,
                    'footprint_margin': 1.0, **header},
        'formations': [
            {'id': 1, 'scheme': 'servo', 'mass': 2.0,
             'agents': [{'id': 1, 'offset': [0, 0, 0], 'initial_position': [0, 0, 0]}],
             'plan': {'start': [0, 0, 20], 'yaw': 0.0,
                      'legs': [{'phase': 'join', 'duration': 40}]}},
            {'id': 2, 'scheme': 'model_following', 'mass': 3.0,
             'agents': [{'id': 4, 'offset': [0, 0, 0], 'initial_position': [-20, 0, 0]}],
             'plan': {'start': f2_start, 'yaw': 0.0, 'legs': f2_legs},
             'feedforward': feedforward},
        ],
    }
    return parse_mission(data)


# --------------------------------------------------------------------------
# Footprints
# --------------------------------------------------------------------------

def test_convex_hull_drops_interior_and_collinear_points() -> None:
    hull = convex_hull([[0, 0], [2, 0], [1, 0], [2, 2], [0, 2], [1, 1]])
    assert set(hull) == {(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0)}
    assert convex_hull([[0, 0], [1, 1], [2, 2]]) == ((0.0, 0.0), (2.0, 2.0))
    assert convex_hull([[3, 4]]) == ((3.0, 4.0),)


def test_footprint_distance_between_separate_squares() -> None:
    square = [[0, 0, 0], [2, 0, 0], [2, 2, 0], [0, 2, 0]]
    a = footprint([0, 0, 10], square, 1.0)
    b = footprint([5, 0, 10], square, 1.0)
    c = footprint([1, 4, 10], square, 0.0)
    assert footprint_distance(a, b) == pytest.approx(3.0, abs=1e-12)
    assert footprint_distance(a, c) == pytest.approx(2.0, abs=1e-12)   # edge to edge (y)
    assert not footprints_overlap(a, b)                                # 3 > 1 + 1
    assert footprints_overlap(a, footprint([4, 0, 10], square, 1.0))  # 2 <= 1 + 1, touching


def test_footprint_contained_in_another_overlaps() -> None:
    big = footprint([0, 0, 0], [[-10, -10, 0], [10, -10, 0], [10, 10, 0], [-10, 10, 0]], 0.0)
    small = footprint([0, 0, 0], [[0, 0, 0]], 0.0)
    assert footprint_distance(big, small) == 0.0
    assert footprints_overlap(small, big)


def test_crossing_footprints_overlap() -> None:
    bar_x = footprint([0, 0, 0], [[-5, 0, 0], [5, 0, 0]], 0.0)
    bar_y = footprint([0, 0, 0], [[0, -5, 0], [0, 5, 0]], 0.0)
    assert footprint_distance(bar_x, bar_y) == 0.0


def test_vertical_gap_uses_the_offsets_altitude_band() -> None:
    own = footprint([0, 0, 20], [[0, 0, -1], [5, 0, 2]], 0.0)
    peer = footprint([0, 0, 10], [[0, 0, 0], [5, 0, 3]], 0.0)
    assert (own.z_low, own.z_high) == (-1.0, 2.0)
    assert vertical_gap(20.0, own, 10.0, peer) == pytest.approx(6.0)   # 19 - 13
    assert vertical_gap(10.0, peer, 20.0, own) == pytest.approx(6.0)
    assert vertical_gap(12.0, own, 10.0, peer) < 0.0                  # bands interleave


def test_footprint_refuses_bad_shapes() -> None:
    with pytest.raises(ValueError, match=r'offsets: expected finite values of shape \(n, 3\)'):
        footprint([0, 0, 0], [[0, 0]], 1.0)
    with pytest.raises(ValueError, match='margin: expected a finite number >= 0 m'):
        footprint([0, 0, 0], [[0, 0, 0]], -1.0)


# --------------------------------------------------------------------------
# Plan-time checks
# --------------------------------------------------------------------------

def test_plan_times_include_leg_boundaries_and_the_end() -> None:
    mission = load_mission(MISSIONS / 'test_short.yaml')
    times = plan_times(mission, 0.5)
    assert times[0] == 0.0 and times[-1] == mission.duration
    for formation in mission.formations:
        for leg in formation.legs:
            assert np.any(times == leg.start_time)
    assert np.all(np.diff(times) > 0.0)


def test_min_slot_distance_on_a_hand_built_crossing() -> None:
    # Formation 2 passes under formation 1's hovering agent at (0, 0, 20): its VL
    # goes from (-20, 0, 12) to (20, 0, 12) at 2 m/s after a 5 s join, so it is
    # right below, 8 m away, at t = 5 + 20 / 2 = 15 s.
    mission = two_single_agent_formations(
        [{'phase': 'join', 'duration': 5},
         {'phase': 'track', 'to': [20, 0, 12], 'speed': 2.0}],
        [-20, 0, 12])
    closest = min_slot_distance(mission, 0.5)
    assert closest.distance == pytest.approx(8.0, abs=1e-9)
    assert closest.time == pytest.approx(15.0, abs=1e-9)
    assert (closest.agents, closest.formations) == ((1, 4), (1, 2))


def test_min_slot_distance_within_a_formation_is_the_least_offset_distance() -> None:
    closest = min_slot_distance(load_mission(MISSIONS / 'formation1.yaml'))
    assert closest.distance == pytest.approx(math.hypot(30.0, 20.0), abs=1e-9)
    assert closest.agents == (1, 2)


def test_min_slot_distance_of_a_single_agent_is_infinite() -> None:
    mission = two_single_agent_formations([{'phase': 'join', 'duration': 5}], [100, 0, 12])
    lone = replace(mission, formations=mission.formations[:1])
    assert min_slot_distance(lone).distance == math.inf
    assert min_slot_distance(lone).agents is None


def test_altitude_conflict_is_found_at_the_first_sampled_time() -> None:
    # Formation 2 climbs straight up under formation 1 (z = 20) from z = 5 at 1 m/s
    # after a 10 s join (constant speed, the paper's law): the gap 20 - z2 drops below
    # 10 m just after t = 15 s.
    mission = two_single_agent_formations(
        [{'phase': 'join', 'duration': 10},
         {'phase': 'track', 'to': [0, 0, 13], 'speed': 1.0}],
        [0, 0, 5], feedforward=False)
    assert check_altitude_separation(mission) is None          # 7 m >= 5 m required
    conflict = check_altitude_separation(replace(mission, min_altitude_separation=10.0), 0.5)
    assert conflict is not None
    assert conflict.time == pytest.approx(15.5, abs=1e-9)
    assert conflict.formations == (1, 2)
    assert conflict.vertical_gap == pytest.approx(9.5, abs=1e-9)
    assert conflict.required == 10.0


def test_altitude_check_samples_the_blended_law_of_feedforward_track_legs() -> None:
    # The same climb with feed-forward: 2 s ramps, 8 m in 8 s at a peak of 8 / 6 m/s;
    # between the ramps z2 = 5 + 8 (tau - 1) / 6, so the gap is 10 m at tau = 4.75 s and
    # the first sample below it is t = 15 s (constant speed: 15.5 s).
    mission = two_single_agent_formations(
        [{'phase': 'join', 'duration': 10},
         {'phase': 'track', 'to': [0, 0, 13], 'speed': 1.0}],
        [0, 0, 5])
    assert mission.formations[1].legs[1].blend == 2.0
    conflict = check_altitude_separation(replace(mission, min_altitude_separation=10.0), 0.5)
    assert conflict is not None
    assert conflict.time == pytest.approx(15.0, abs=1e-9)
    assert conflict.vertical_gap == pytest.approx(15.0 - 8.0 * 4.0 / 6.0, abs=1e-9)


def test_no_altitude_conflict_when_footprints_are_apart() -> None:
    mission = two_single_agent_formations([{'phase': 'join', 'duration': 5}], [30, 0, 20])
    assert check_altitude_separation(replace(mission, min_altitude_separation=10.0)) is None


def test_bars_whose_bounding_boxes_overlap_conflict_only_when_their_hulls_are_near() -> None:
    # Two diagonal bars at one altitude: formation 2's runs 8 m east and 8 m north of
    # formation 1's, so their X-Y bounding boxes overlap while the bars stay
    # 16 / sqrt(2) = 11.3 m apart: apart with margins of 1 m, overlapping with 6 m.
    bar = [[0, 0, 0], [5, -5, 0], [10, -10, 0]]
    data = {
        'mission': {'name': 'bars', 'min_separation': 2.0, 'min_altitude_separation': 5.0,
                    'footprint_margin': 1.0},
        'formations': [
            {'id': f + 1, 'scheme': 'servo', 'mass': 2.0,
             'agents': [{'id': 3 * f + a + 1, 'offset': bar[a],
                         'initial_position': [10 * a, 10 * f, 0]} for a in range(3)],
             'plan': {'start': [8 * f, 8 * f, 20], 'yaw': 0.0,
                      'legs': [{'phase': 'join', 'duration': 5}]}}
            for f in range(2)],
    }
    mission = parse_mission(data)
    assert check_altitude_separation(mission) is None
    conflict = check_altitude_separation(replace(mission, footprint_margin=6.0))
    assert conflict is not None and (conflict.time, conflict.formations) == (0.0, (1, 2))


def test_altitude_conflict_is_found_between_every_pair_of_formations() -> None:
    # Four single agents 20 m apart in x, formation 4 2 m above the others: it flies
    # west at 1 m/s after a 5 s join, and its footprint touches formation 3's
    # (1 m + 1 m margins) at x = 42 m, t = 5 + 18 = 23 s; 1-2 and 2-3 never touch.
    data = {
        'mission': {'name': 'four', 'min_separation': 1.0, 'min_altitude_separation': 1.0,
                    'footprint_margin': 1.0},
        'formations': [
            {'id': f + 1, 'scheme': 'servo', 'mass': 2.0,
             'agents': [{'id': f + 1, 'offset': [0, 0, 0], 'initial_position': [20 * f, 0, 0]}],
             'plan': {'start': [20 * f, 0, 20 + 2 * (f == 3)], 'yaw': 0.0,
                      'legs': [{'phase': 'join', 'duration': 5}]}}
            for f in range(4)],
    }
    data['formations'][3]['plan']['legs'].append({'phase': 'track', 'to': [41.5, 0, 22],
                                                  'speed': 1.0})
    data['formations'][3]['feedforward'] = False                  # constant speed
    mission = parse_mission(data)
    conflict = check_altitude_separation(replace(mission, min_altitude_separation=5.0), 0.5)
    assert conflict is not None and conflict.formations == (3, 4)
    assert conflict.time == pytest.approx(23.0, abs=1e-9)
    assert conflict.vertical_gap == pytest.approx(2.0, abs=1e-12)


def test_paper_scenario_keeps_both_separations() -> None:
    mission = load_mission(MISSIONS / 'paper_scenario.yaml')
    assert min_slot_distance(mission).distance >= mission.min_separation
    assert check_altitude_separation(mission) is None


# --------------------------------------------------------------------------
# Run-time altitude guard
# --------------------------------------------------------------------------

SQUARE = [[-10, -10, 0], [10, -10, 0], [10, 10, 0], [-10, 10, 0]]
HERE = footprint([0, 0, 0], SQUARE, 5.0)
THERE = footprint([15, 0, 0], SQUARE, 5.0)        # overlapping HERE
FAR = footprint([200, 0, 0], SQUARE, 5.0)


def test_guard_passes_the_desired_altitude_when_separated() -> None:
    decision = safe_altitude(30.0, HERE, 20.0, THERE, 8.0, last_safe_altitude=29.0)
    assert decision == (30.0, False, 'separated from the peer')


def test_guard_passes_when_footprints_are_apart_even_at_the_same_altitude() -> None:
    altitude, held, _ = safe_altitude(20.0, HERE, 20.0, FAR, 8.0, last_safe_altitude=20.0)
    assert (altitude, held) == (20.0, False)


def test_guard_passes_without_a_peer_report() -> None:
    altitude, held, reason = safe_altitude(20.0, HERE, None, None, 8.0)
    assert (altitude, held) == (20.0, False)
    assert 'no report' in reason


def test_guard_holds_the_last_safe_altitude_when_the_desired_one_is_too_close() -> None:
    decision = safe_altitude(25.0, HERE, 20.0, THERE, 8.0, last_safe_altitude=28.5)
    assert decision.altitude == 28.5
    assert decision.held
    assert 'holding 28.50 m' in decision.reason


def test_guard_accepts_exactly_the_minimum_separation() -> None:
    altitude, held, _ = safe_altitude(28.0, HERE, 20.0, THERE, 8.0, last_safe_altitude=29.0)
    assert (altitude, held) == (28.0, False)


def test_guard_holds_below_the_peer_too() -> None:
    altitude, held, _ = safe_altitude(14.0, HERE, 20.0, THERE, 8.0, last_safe_altitude=11.0)
    assert (altitude, held) == (11.0, True)


def test_guard_refuses_to_jump_across_the_peer() -> None:
    # Desired is clear of the peer but on the other side of it from where we are.
    altitude, held, _ = safe_altitude(30.0, HERE, 20.0, THERE, 8.0, last_safe_altitude=10.0)
    assert (altitude, held) == (10.0, True)


def test_guard_moves_clear_when_the_peer_came_closer_than_the_last_safe_altitude() -> None:
    altitude, held, reason = safe_altitude(26.0, HERE, 20.0, THERE, 8.0, last_safe_altitude=25.0)
    assert (altitude, held) == (28.0, True)
    assert 'moving above' in reason


def test_guard_without_a_last_altitude_moves_to_the_nearer_side() -> None:
    assert safe_altitude(17.0, HERE, 20.0, THERE, 8.0)[:2] == (12.0, True)
    assert safe_altitude(24.0, HERE, 20.0, THERE, 8.0)[:2] == (28.0, True)
    assert safe_altitude(20.0, HERE, 20.0, THERE, 8.0, prefer_above=True)[:2] == (28.0, True)
    assert safe_altitude(20.0, HERE, 20.0, THERE, 8.0, prefer_above=False)[:2] == (12.0, True)


def test_guard_margin_widens_the_required_gap() -> None:
    altitude, held, _ = safe_altitude(28.0, HERE, 20.0, THERE, 8.0, last_safe_altitude=31.0,
                                      margin=2.0)
    assert (altitude, held) == (31.0, True)


def test_guard_treats_an_unknown_peer_footprint_as_overlapping() -> None:
    altitude, held, _ = safe_altitude(22.0, HERE, 20.0, None, 8.0, last_safe_altitude=30.0)
    assert (altitude, held) == (30.0, True)


def test_guard_accounts_for_offset_altitudes() -> None:
    tall = Footprint(HERE.hull, HERE.margin, z_low=-3.0, z_high=0.0)   # lowest slot 3 m below VL
    altitude, held, _ = safe_altitude(29.0, tall, 20.0, THERE, 8.0, last_safe_altitude=32.0)
    assert (altitude, held) == (32.0, True)                             # 29 - 3 = 26 < 28


def test_guard_never_commands_inside_the_forbidden_band() -> None:
    rng = np.random.default_rng(7)
    for _ in range(500):
        desired, peer, last = rng.uniform(0.0, 40.0, 3)
        altitude, _, _ = safe_altitude(float(desired), HERE, float(peer), THERE, 8.0,
                                       last_safe_altitude=float(last))
        assert abs(altitude - peer) >= 8.0 - 1e-9


def test_guard_refuses_non_finite_inputs() -> None:
    with pytest.raises(ValueError, match='own_desired_altitude: expected a finite number'):
        safe_altitude(float('nan'), HERE, 20.0, THERE, 8.0)
    with pytest.raises(ValueError, match='min_separation: expected > 0 m'):
        safe_altitude(20.0, HERE, 20.0, THERE, 0.0)
