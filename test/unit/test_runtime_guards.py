"""Run-time guards of the agent: separation hold with hysteresis, geofence clamp, status."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import qf_model as dyn
from qf_agent.agent_core import AgentCore
from qf_agent.failover.source_selection import Command
from qf_agent.separation_guard import SeparationGuard
from qf_agent.settings import AgentSettings

SLOT = np.array([10.0, 0.0, 10.0, 0.5])  # [m, m, m, rad]


def guard() -> SeparationGuard:
    return SeparationGuard(min_separation=5.0, hysteresis=1.0)


def test_a_far_neighbour_leaves_the_reference_untouched() -> None:
    out = guard().update(SLOT, np.array([0.0, 0.0, 10.0]), np.array([0.0, 20.0, 10.0]))
    assert not out.holding
    assert out.reference is SLOT


def test_a_neighbour_within_min_separation_makes_the_agent_hold_where_it_is() -> None:
    g = guard()
    here = np.array([1.0, 2.0, 10.0])
    out = g.update(SLOT, here, np.array([5.0, 2.0, 10.0]))  # 4 m < 5 m, slot 5.4 m away
    assert out.holding and g.holding
    assert_array_equal(out.reference, [1.0, 2.0, 10.0, 0.5])
    # the vehicle drifted on: the hold point stays where the guard engaged
    out = g.update(SLOT, np.array([1.5, 2.0, 10.0]), np.array([5.0, 2.0, 10.0]))
    assert_array_equal(out.reference, [1.0, 2.0, 10.0, 0.5])


def test_the_hold_ends_only_beyond_min_separation_plus_the_hysteresis() -> None:
    g = guard()
    neighbour = np.array([0.0, 0.0, 10.0])
    g.update(SLOT + [0, 0, 0, 0], np.array([4.0, 0.0, 10.0]), neighbour)
    slot_near = np.array([3.0, 0.0, 10.0, 0.0])  # the slot itself is too close
    assert g.update(slot_near, np.array([5.5, 0.0, 10.0]), neighbour).holding  # 5.5 < 6
    out = g.update(slot_near, np.array([6.5, 0.0, 10.0]), neighbour)  # 6.5 > 6: released
    assert not out.holding
    assert_array_equal(out.reference, slot_near)


def test_while_holding_a_slot_that_leads_away_from_the_neighbour_is_followed() -> None:
    g = guard()
    neighbour = np.array([0.0, 0.0, 10.0])
    away = np.array([-10.0, 0.0, 10.0, 0.0])  # 10 m from the neighbour
    out = g.update(away, np.array([-4.0, 0.0, 10.0]), neighbour)
    assert out.holding
    assert_array_equal(out.reference, away)


def test_without_a_neighbour_or_with_min_separation_zero_the_guard_is_off() -> None:
    g = guard()
    g.update(SLOT, np.array([0.0, 0.0, 10.0]), np.array([1.0, 0.0, 10.0]))
    assert not g.update(SLOT, np.array([0.0, 0.0, 10.0]), None).holding
    off = SeparationGuard(0.0, 1.0)
    assert not off.enabled
    assert not off.update(SLOT, np.zeros(3), np.zeros(3)).holding


def test_negative_distances_are_refused() -> None:
    with pytest.raises(ValueError, match=">= 0"):
        SeparationGuard(-1.0, 1.0)


# -- in the agent core ------------------------------------------------------------------

def core(**changes: object) -> AgentCore:
    return AgentCore(dataclasses.replace(AgentSettings(), **changes))  # type: ignore[arg-type]


def hover_at(x: float, y: float, z: float) -> np.ndarray:
    state = np.zeros(dyn.N_STATES)
    state[[dyn.X, dyn.Y, dyn.Z]] = (x, y, z)
    return state


def uplink(agent: AgentCore, position: tuple[float, float, float], now: float) -> None:
    agent.on_uplink(Command(station="formation1/ground_station", seq=int(now * 100) + 1,
                            phase="track", mission_time=now, position=position, yaw=0.0,
                            stamp=now), now)


def run_periods(agent: AgentCore, state: np.ndarray, start: float, count: int) -> float:
    now = start
    for _ in range(count):
        agent.on_odometry(state, now)
        agent.step(now)
        now += agent.period
    return now


def test_a_slot_outside_the_geofence_is_clamped_and_reported() -> None:
    agent = core(geofence_shape="box", geofence_bounds=(-20.0, 20.0, -20.0, 20.0),
                 geofence_ceiling=15.0)
    uplink(agent, (50.0, 0.0, 30.0), 0.0)  # beyond x_max and the ceiling
    run_periods(agent, hover_at(0.0, 0.0, 10.0), 0.0, 3)
    report = agent.report(0.03)
    assert report.geofence_clamped
    assert report.commanded_position == (50.0, 0.0, 30.0)  # the slot as commanded
    y_r = agent.controller.reference_output
    assert y_r is not None
    assert_allclose(y_r[:3], [20.0, 0.0, 15.0])  # what is tracked: clamped


def test_a_slot_inside_the_geofence_is_not_reported_clamped() -> None:
    agent = core(geofence_shape="cylinder", geofence_bounds=(0.0, 0.0, 100.0),
                 geofence_ceiling=50.0)
    uplink(agent, (10.0, 0.0, 20.0), 0.0)
    run_periods(agent, hover_at(0.0, 0.0, 10.0), 0.0, 3)
    assert not agent.report(0.03).geofence_clamped


def test_a_close_watched_neighbour_makes_the_agent_hold_and_report_it() -> None:
    agent = core(agent=1, min_separation=5.0, separation_hysteresis=1.0)
    uplink(agent, (20.0, 0.0, 10.0), 0.0)
    agent.neighbours.heard(2, (3.0, 0.0, 10.0), 0.0)  # 3 m away, slot beyond it
    run_periods(agent, hover_at(0.0, 0.0, 10.0), 0.0, 3)
    report = agent.report(0.03)
    assert report.separation_hold
    y_r = agent.controller.reference_output
    assert y_r is not None
    assert_allclose(y_r[:3], [0.0, 0.0, 10.0])  # holds where it is
    agent.neighbours.heard(2, (7.0, 0.0, 10.0), 0.05)  # 7 m > 5 + 1: released
    run_periods(agent, hover_at(0.0, 0.0, 10.0), 0.05, 2)
    assert not agent.report(0.07).separation_hold
