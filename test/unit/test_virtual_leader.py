"""Virtual leader: positions at known times, chaining, sweep amplitude and period, done;
the blended track law of feed-forward formations (speed ramps at the leg ends)."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from qf_mission import FormationPlan, VirtualLeaderTrajectory, parse_mission
from qf_mission.model import DEFAULT_LEADER_BLEND

TOL = 1e-9


def plan(legs: list[dict[str, Any]], start: list[float] | None = None,
         yaw: float = 0.25, **options: Any) -> FormationPlan:
    """One single-agent formation flying ``legs`` from ``start``; ``options`` are added to
    the formation (by default ``feedforward: false``, the paper's constant-speed law)."""
    data = {
        'mission': {'name': 'vl', 'min_separation': 1.0, 'min_altitude_separation': 1.0,
                    'footprint_margin': 0.0, 'max_speed': 6.0},
        'formations': [{
            'id': 1, 'scheme': 'servo', 'mass': 2.0,
            'agents': [{'id': 1, 'offset': [0, 0, 0], 'initial_position': [0, 0, 0]}],
            'plan': {'start': start or [0, 0, 10], 'yaw': yaw, 'legs': legs},
            **({'feedforward': False} | options),
        }],
    }
    return parse_mission(data).formation(1)


# join 10 s at (0,0,10); track 3-4-5 to (30,40,10) at 5 m/s (10 s); track (4,8,8) to
# (34,48,18) at 4 m/s (3 s); sweep +y 60 m at 3 m/s (20 s), A = 4, P = 20; hover 5 s.
HAND = [
    {'phase': 'join', 'duration': 10},
    {'phase': 'track', 'to': [30, 40, 10], 'speed': 5.0},
    {'phase': 'track', 'to': [34, 48, 18], 'speed': 4.0},
    {'phase': 'sweep', 'to': [34, 108, 18], 'speed': 3.0, 'amplitude': 4.0, 'period': 20.0},
    {'phase': 'hover', 'duration': 5},
]


@pytest.fixture
def hand() -> VirtualLeaderTrajectory:
    return VirtualLeaderTrajectory(plan(HAND))


@pytest.mark.parametrize('t, position, phase, leg', [
    (0.0, (0, 0, 10), 'join', 0),
    (5.0, (0, 0, 10), 'join', 0),
    (10.0, (0, 0, 10), 'track', 1),          # boundary belongs to the leg that starts
    (14.0, (12, 16, 10), 'track', 1),
    (20.0, (30, 40, 10), 'track', 2),
    (21.5, (32, 44, 14), 'track', 2),
    (23.0, (34, 48, 18), 'sweep', 3),
    (28.0, (30, 63, 18), 'sweep', 3),        # tau 5: sin = 1, left of +y is -x
    (33.0, (34, 78, 18), 'sweep', 3),        # tau 10: sin = 0
    (38.0, (38, 93, 18), 'sweep', 3),        # tau 15: sin = -1
    (43.0, (34, 108, 18), 'hover', 4),
    (46.0, (34, 108, 18), 'hover', 4),
    (48.0, (34, 108, 18), 'done', 5),
    (1000.0, (34, 108, 18), 'done', 5),
])
def test_sample_matches_hand_computed_positions(hand: VirtualLeaderTrajectory, t: float,
                                                position: tuple[float, float, float],
                                                phase: str, leg: int) -> None:
    sample = hand.sample(t)
    np.testing.assert_allclose(sample.position, position, atol=TOL, rtol=0)
    assert (sample.phase, sample.leg_index, sample.yaw, sample.time) == (phase, leg, 0.25, t)


def test_duration_is_the_sum_of_the_legs(hand: VirtualLeaderTrajectory) -> None:
    assert hand.duration == pytest.approx(48.0, abs=TOL)
    assert hand.sample(hand.duration).phase == 'done'
    assert hand.sample(hand.duration - 1e-6).phase == 'hover'


def test_track_velocity_is_constant_speed_along_the_leg(hand: VirtualLeaderTrajectory) -> None:
    np.testing.assert_allclose(hand.sample(10.0).velocity, (3, 4, 0), atol=TOL, rtol=0)
    np.testing.assert_allclose(hand.sample(19.9).velocity, (3, 4, 0), atol=TOL, rtol=0)
    assert float(np.linalg.norm(hand.sample(21.0).velocity)) == pytest.approx(4.0, abs=TOL)
    np.testing.assert_allclose(hand.sample(5.0).velocity, (0, 0, 0), atol=0)
    np.testing.assert_allclose(hand.sample(50.0).velocity, (0, 0, 0), atol=0)


def test_sweep_velocity_adds_the_lateral_derivative(hand: VirtualLeaderTrajectory) -> None:
    omega_a = 4.0 * 2.0 * math.pi / 20.0
    np.testing.assert_allclose(hand.sample(23.0).velocity, (-omega_a, 3, 0), atol=TOL, rtol=0)
    np.testing.assert_allclose(hand.sample(28.0).velocity, (0, 3, 0), atol=TOL, rtol=0)


def test_samples_are_read_only(hand: VirtualLeaderTrajectory) -> None:
    with pytest.raises(ValueError):
        hand.sample(14.0).position[0] = 1.0


def test_position_is_continuous_across_leg_boundaries(hand: VirtualLeaderTrajectory) -> None:
    for leg in hand.plan.legs[1:]:
        before = hand.sample(leg.start_time - 1e-9).position
        after = hand.sample(leg.start_time).position
        np.testing.assert_allclose(before, after, atol=1e-7, rtol=0)


def test_sample_many_agrees_with_sample(hand: VirtualLeaderTrajectory) -> None:
    times = np.concatenate([np.linspace(0.0, 60.0, 241),
                            [leg.start_time for leg in hand.plan.legs]])
    many = hand.sample_many(times)
    assert many.shape == (times.size, 3)
    for t, row in zip(times, many, strict=True):
        np.testing.assert_allclose(row, hand.sample(float(t)).position, atol=TOL, rtol=0)


def test_sweep_has_the_commanded_amplitude_and_period() -> None:
    # Oblique sweep (direction (3, 4) / 5), 100 m at 2 m/s = 50 s = 2.5 periods of 20 s.
    trajectory = VirtualLeaderTrajectory(plan([
        {'phase': 'join', 'duration': 1},
        {'phase': 'sweep', 'to': [60, 80, 10], 'speed': 2.0, 'amplitude': 7.0, 'period': 20.0},
    ]))
    direction = np.array([0.6, 0.8, 0.0])
    lateral = np.array([-0.8, 0.6, 0.0])
    tau = np.linspace(0.0, 50.0, 5001)
    positions = trajectory.sample_many(1.0 + tau) - np.array([0.0, 0.0, 10.0])
    across = positions @ lateral
    along = positions @ direction
    np.testing.assert_allclose(along, 2.0 * tau, atol=1e-9, rtol=0)
    np.testing.assert_allclose(across, 7.0 * np.sin(2.0 * math.pi * tau / 20.0), atol=1e-9, rtol=0)
    np.testing.assert_allclose(positions[:, 2], 0.0, atol=0)      # in the X-Y plane
    assert float(across.max()) == pytest.approx(7.0, abs=1e-9)
    assert float(across.min()) == pytest.approx(-7.0, abs=1e-9)
    # one period later the lateral offset repeats
    k = 1000                                                       # tau = 10 s
    assert across[k + 2000] == pytest.approx(across[k], abs=1e-9)  # tau = 30 s


def test_sweep_ends_on_its_line_at_the_target() -> None:
    trajectory = VirtualLeaderTrajectory(plan([
        {'phase': 'join', 'duration': 2},
        {'phase': 'sweep', 'to': [60, 80, 10], 'speed': 2.0, 'amplitude': 7.0, 'period': 20.0},
    ]))
    np.testing.assert_allclose(trajectory.sample(trajectory.duration).position, (60, 80, 10),
                               atol=1e-9, rtol=0)


def test_negative_or_nan_time_is_refused(hand: VirtualLeaderTrajectory) -> None:
    with pytest.raises(ValueError, match='t: expected a finite mission time >= 0 s'):
        hand.sample(-0.1)
    with pytest.raises(ValueError, match='t: expected a finite mission time'):
        hand.sample(float('nan'))
    with pytest.raises(ValueError, match='times: expected finite mission times'):
        hand.sample_many([0.0, -1.0])


def test_legs_that_do_not_chain_are_refused() -> None:
    formation = plan(HAND)
    broken = list(formation.legs)
    broken[2] = replace(broken[2], start=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=r'legs\[2\] expected to start at t = 20 s'):
        VirtualLeaderTrajectory(replace(formation, legs=tuple(broken)))


def test_sweep_acceleration_is_the_derivative_of_its_velocity(
        hand: VirtualLeaderTrajectory) -> None:
    for leg in hand.plan.legs:
        if leg.phase != 'sweep':
            continue
        t, h = leg.start_time + 0.37 * leg.duration, 1e-5
        numeric = (hand.sample(t + h).velocity - hand.sample(t - h).velocity) / (2 * h)
        assert np.allclose(hand.sample(t).acceleration, numeric, atol=1e-6)
    track = next(leg for leg in hand.plan.legs if leg.phase == 'track')
    assert np.all(hand.sample(track.start_time + 0.5).acceleration == 0.0)


# --------------------------------------------------------------------------
# Blended track legs (feedforward: true)
# --------------------------------------------------------------------------

# join 5 s; track 72 m in x at 3 m/s (24 s); track 30-40-0 back at 4 m/s (12.5 s); hover 4 s.
BLENDED = [
    {'phase': 'join', 'duration': 5},
    {'phase': 'track', 'to': [72, 0, 10], 'speed': 3.0},
    {'phase': 'track', 'to': [42, -40, 10], 'speed': 4.0},
    {'phase': 'hover', 'duration': 4},
]


@pytest.fixture
def blended() -> VirtualLeaderTrajectory:
    return VirtualLeaderTrajectory(plan(BLENDED, feedforward=True, leader_blend=3.0))


def test_feedforward_track_legs_keep_start_end_and_duration(
        blended: VirtualLeaderTrajectory) -> None:
    paper = VirtualLeaderTrajectory(plan(BLENDED))
    assert [leg.blend for leg in blended.plan.legs] == [0.0, 3.0, 3.0, 0.0]
    for mine, theirs in zip(blended.plan.legs, paper.plan.legs, strict=True):
        assert (mine.start_time, mine.duration, mine.start, mine.end) == \
            (theirs.start_time, theirs.duration, theirs.start, theirs.end)
        np.testing.assert_allclose(blended.sample(mine.start_time).position, mine.start,
                                   atol=TOL, rtol=0)
        np.testing.assert_allclose(blended.sample(mine.end_time - 1e-12).position, mine.end,
                                   atol=1e-9, rtol=0)
    assert blended.duration == paper.duration == pytest.approx(45.5, abs=TOL)


def test_blended_track_ramps_from_rest_to_the_peak_speed_and_back(
        blended: VirtualLeaderTrajectory) -> None:
    leg = blended.plan.legs[1]
    peak = 72.0 / (24.0 - 3.0)
    assert leg.peak_speed == pytest.approx(peak, abs=TOL)
    for tau in (0.0, 24.0 - 1e-12):
        sample = blended.sample(5.0 + tau)
        np.testing.assert_allclose(sample.velocity, 0.0, atol=1e-9)
        np.testing.assert_allclose(sample.acceleration, 0.0, atol=1e-9)
    for tau in (3.0, 10.0, 21.0):                 # between the ramps: constant speed
        sample = blended.sample(5.0 + tau)
        np.testing.assert_allclose(sample.velocity, (peak, 0, 0), atol=TOL, rtol=0)
        np.testing.assert_allclose(sample.acceleration, 0.0, atol=TOL)
        np.testing.assert_allclose(sample.position[0], peak * (tau - 1.5), atol=TOL, rtol=0)
    mid_ramp = blended.sample(5.0 + 1.5)          # sigma(1/2) = 1/2, sigma'(1/2) = 15/8
    np.testing.assert_allclose(mid_ramp.velocity, (peak / 2, 0, 0), atol=TOL, rtol=0)
    np.testing.assert_allclose(mid_ramp.acceleration, (1.875 * peak / 3.0, 0, 0),
                               atol=TOL, rtol=0)
    speeds = [float(np.linalg.norm(blended.sample(t).velocity))
              for t in np.linspace(5.0, 28.999, 2001)]
    assert max(speeds) == pytest.approx(peak, abs=1e-9)


def test_blended_velocity_and_acceleration_are_the_exact_derivatives(
        blended: VirtualLeaderTrajectory) -> None:
    h = 1e-5
    for leg in blended.plan.legs[1:3]:
        for fraction in (0.01, 0.07, 0.125, 0.3, 0.5, 0.9, 0.96, 0.99):
            t = leg.start_time + fraction * leg.duration
            sample = blended.sample(t)
            before, after = blended.sample(t - h), blended.sample(t + h)
            np.testing.assert_allclose(sample.velocity,
                                       (after.position - before.position) / (2 * h),
                                       atol=1e-6, rtol=0)
            np.testing.assert_allclose(sample.acceleration,
                                       (after.velocity - before.velocity) / (2 * h),
                                       atol=1e-5, rtol=0)


def test_blended_state_is_continuous_across_every_leg_boundary(
        blended: VirtualLeaderTrajectory) -> None:
    for leg in blended.plan.legs[1:]:
        before, after = blended.sample(leg.start_time - 1e-9), blended.sample(leg.start_time)
        np.testing.assert_allclose(before.position, after.position, atol=1e-7, rtol=0)
        np.testing.assert_allclose(before.velocity, after.velocity, atol=1e-7, rtol=0)
        np.testing.assert_allclose(before.acceleration, after.acceleration, atol=1e-6, rtol=0)
        np.testing.assert_allclose(after.velocity, 0.0, atol=TOL)   # rest at every boundary


def test_sample_many_agrees_with_sample_on_blended_legs(
        blended: VirtualLeaderTrajectory) -> None:
    times = np.concatenate([np.linspace(0.0, 50.0, 1001),
                            [leg.start_time for leg in blended.plan.legs]])
    for t, row in zip(times, blended.sample_many(times), strict=True):
        np.testing.assert_allclose(row, blended.sample(float(t)).position, atol=TOL, rtol=0)


def test_a_track_leg_shorter_than_two_blends_ramps_over_half_of_it() -> None:
    trajectory = VirtualLeaderTrajectory(plan([
        {'phase': 'join', 'duration': 1},
        {'phase': 'track', 'to': [10, 0, 10], 'speed': 2.0},      # 5 s
    ], feedforward=True, leader_blend=4.0))
    leg = trajectory.plan.legs[1]
    assert leg.blend == pytest.approx(2.5)
    assert leg.peak_speed == pytest.approx(4.0)                    # 2 x the mean speed
    np.testing.assert_allclose(trajectory.sample(3.5).velocity, (4.0, 0, 0), atol=TOL, rtol=0)


def test_the_default_blend_applies_to_feedforward_formations_only() -> None:
    legs = BLENDED[:2]
    assert plan(legs, feedforward=True).legs[1].blend == DEFAULT_LEADER_BLEND
    assert plan(legs, feedforward=True, leader_blend=0.0).legs[1].blend == 0.0
    assert plan(legs).legs[1].blend == 0.0


def test_feedforward_false_flies_the_constant_speed_law_bit_for_bit() -> None:
    trajectory = VirtualLeaderTrajectory(plan(HAND))
    times = np.linspace(0.0, 50.0, 1001)
    for t in times:
        index = trajectory.leg_index(float(t))
        if index == len(HAND):
            continue
        leg = trajectory.plan.legs[index]
        if leg.phase != 'track':
            continue
        tau = float(t) - leg.start_time
        start, end = np.asarray(leg.start, dtype=float), np.asarray(leg.end, dtype=float)
        sample = trajectory.sample(float(t))
        assert np.array_equal(sample.position,
                              start + np.outer(np.array([tau]) / leg.duration, end - start)[0])
        assert np.array_equal(sample.velocity, (end - start) / leg.duration)
        assert np.array_equal(sample.acceleration, np.zeros(3))


def test_a_blend_on_a_sweep_or_longer_than_half_the_leg_is_refused() -> None:
    formation = plan(BLENDED, feedforward=True)
    legs = list(formation.legs)
    legs[1] = replace(legs[1], blend=legs[1].duration)
    with pytest.raises(ValueError, match=r'legs\[1\]\.blend expected 0, or in \(0, duration'):
        VirtualLeaderTrajectory(replace(formation, legs=tuple(legs)))
