"""Behaviour of the agent's slot guidance: r = [p_VL + Delta_i, psi_VL], hold and land.

Closed-form checks: the slot is the virtual-leader (VL) position plus the world-frame
offset (not rotated by the yaw), holding repeats the last tracked slot, and landing
descends the reference height by ``landing_rate * dt`` per period down to the ground.
Tolerance: 1e-12 m or rad (sums of a few exact-ish floats).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from qf_agent.failover.source_selection import Command
from qf_agent.guidance import SlotGuidance
from qf_core.vocabulary import AgentMode, Phase

TOL = 1e-12
OFFSET = (1.0, -2.0, 0.5)  # Delta_i [m; world frame]
GROUND = 0.0  # [m]
RATE = 0.5  # landing_rate [m/s]
DT = 0.1  # control period [s]


def command(position: tuple[float, float, float] = (10.0, 20.0, 5.0), yaw: float = 0.0,
            seq: int = 0) -> Command:
    return Command(station="formation1/ground_station", seq=seq, phase="track",
                   mission_time=0.05 * seq, position=position, yaw=yaw, stamp=0.05 * seq)


def guidance(**overrides: float) -> SlotGuidance:
    params = {"ground_height": GROUND, "landing_rate": RATE, "landed_height": 0.05}
    params.update(overrides)
    return SlotGuidance(OFFSET, **params)


# -- the slot -----------------------------------------------------------------------

def test_slot_is_virtual_leader_plus_offset_with_the_leaders_yaw():
    assert_allclose(guidance().slot(command((10.0, 20.0, 5.0), yaw=0.3)),
                    [11.0, 18.0, 5.5, 0.3], atol=TOL)


def test_offset_is_a_world_frame_offset_not_rotated_by_the_yaw():
    straight = guidance().slot(command(yaw=0.0))
    turned = guidance().slot(command(yaw=math.pi / 2))
    assert_allclose(turned[:3], straight[:3], atol=TOL)
    assert turned[3] == pytest.approx(math.pi / 2, abs=TOL)


def test_tracking_references_the_slot_of_the_command():
    out = guidance().update(AgentMode.TRACKING, command(), np.zeros(3), DT)
    assert out.mode == AgentMode.TRACKING
    assert_allclose(out.reference, [11.0, 18.0, 5.5, 0.0], atol=TOL)
    assert_allclose(out.commanded_slot, out.reference, atol=TOL)


def test_plain_mode_strings_are_understood():
    out = guidance().update("tracking", command(), np.zeros(3), DT)
    assert out.mode == "tracking"


# -- waiting and holding ------------------------------------------------------------

def test_waiting_or_no_command_gives_no_reference_motors_off():
    g = guidance()
    assert g.update(AgentMode.WAITING, command(), np.zeros(3), DT) == (
        g.update(AgentMode.TRACKING, None, np.zeros(3), DT))
    out = g.update(AgentMode.WAITING, None, np.zeros(3), DT)
    assert (out.reference, out.mode, out.commanded_slot) == (None, AgentMode.WAITING, None)


def test_holding_keeps_the_last_tracked_slot():
    g = guidance()
    g.update(AgentMode.TRACKING, command((10.0, 20.0, 5.0), seq=1), np.zeros(3), DT)
    out = g.update(AgentMode.HOLDING, command((12.0, 20.0, 5.0), seq=2), np.zeros(3), DT)
    assert out.mode == AgentMode.HOLDING
    assert_allclose(out.reference, [11.0, 18.0, 5.5, 0.0], atol=TOL)
    assert_allclose(out.commanded_slot, [13.0, 18.0, 5.5, 0.0], atol=TOL)


def test_holding_before_any_tracking_holds_the_commands_slot():
    out = guidance().update(AgentMode.HOLDING, command(), np.zeros(3), DT)
    assert_allclose(out.reference, [11.0, 18.0, 5.5, 0.0], atol=TOL)


# -- landing ------------------------------------------------------------------------

def test_landing_descends_from_where_it_is_at_landing_rate_with_the_held_yaw():
    g = guidance()
    g.update(AgentMode.TRACKING, command(yaw=0.7), np.zeros(3), DT)
    here = np.array([3.0, 4.0, 2.0])
    for k in range(1, 6):
        out = g.update(AgentMode.LANDING, command(yaw=0.7), here, DT)
        assert out.mode == AgentMode.LANDING
        assert_allclose(out.reference, [3.0, 4.0, 2.0 - RATE * DT * k, 0.7], atol=TOL)


def test_landing_reference_stops_at_the_ground_height():
    g = guidance(ground_height=1.0)
    here = np.array([0.0, 0.0, 1.2])  # 0.2 m above the ground: more than landed_height
    heights = [g.update(AgentMode.LANDING, command(), here, DT).reference[2]
               for _ in range(5)]
    assert_allclose(heights, [1.15, 1.1, 1.05, 1.0, 1.0], atol=TOL)


def test_landing_ends_landed_with_motors_off_within_landed_height_of_the_ground():
    g = guidance(ground_height=1.0, landed_height=0.05)
    above = g.update(AgentMode.LANDING, command(), np.array([0.0, 0.0, 1.06]), DT)
    assert above.mode == AgentMode.LANDING and above.reference is not None
    out = g.update(AgentMode.LANDING, command(), np.array([0.0, 0.0, 1.04]), DT)
    assert (out.reference, out.mode) == (None, AgentMode.LANDED)
    assert_allclose(out.commanded_slot, [11.0, 18.0, 5.5, 0.0], atol=TOL)


def test_tracking_again_ends_the_landing_and_a_new_landing_starts_afresh():
    g = guidance()
    g.update(AgentMode.LANDING, command(), np.array([3.0, 4.0, 2.0]), DT)
    g.update(AgentMode.TRACKING, command(), np.zeros(3), DT)
    out = g.update(AgentMode.LANDING, command(), np.array([7.0, 8.0, 3.0]), DT)
    assert_allclose(out.reference, [7.0, 8.0, 3.0 - RATE * DT, 0.0], atol=TOL)


# -- refusals -----------------------------------------------------------------------

@pytest.mark.parametrize("offset", [(1.0, 2.0), (1.0, math.nan, 0.0)])
def test_offset_other_than_three_finite_numbers_is_refused(offset):
    with pytest.raises(ValueError, match="formation_offset"):
        SlotGuidance(offset)


@pytest.mark.parametrize("rate", [0.0, -0.5, math.nan])
def test_landing_rate_not_positive_is_refused(rate):
    with pytest.raises(ValueError, match="landing_rate"):
        SlotGuidance(OFFSET, landing_rate=rate)


def test_unknown_mode_is_refused():
    with pytest.raises(ValueError, match="unknown mode 'landed'"):
        guidance().update(AgentMode.LANDED, command(), np.zeros(3), DT)


# -- offsets from the command -------------------------------------------------------

def test_a_command_with_an_offset_overrides_the_parameter() -> None:
    g = guidance()
    moved = dataclasses.replace(command(), offset=(-4.0, 3.0, 1.0))
    out = g.update(AgentMode.TRACKING, moved, np.zeros(3), DT)
    assert_allclose(out.commanded_slot, [6.0, 23.0, 6.0, 0.0], atol=TOL)


def test_a_released_agent_lands_where_it_is_without_a_slot() -> None:
    g = guidance()
    g.update(AgentMode.TRACKING, command(), np.array([11.0, 18.0, 5.5]), DT)
    released = dataclasses.replace(command(seq=1), released=True)
    out = g.update(AgentMode.TRACKING, released, np.array([11.0, 18.0, 5.5]), DT)
    assert out.mode == AgentMode.LANDING and out.commanded_slot is None
    assert out.reference is not None
    assert_allclose(out.reference[:3], [11.0, 18.0, 5.5 - RATE * DT], atol=TOL)
    landed = g.update(AgentMode.TRACKING, released, np.array([11.0, 18.0, 0.01]), DT)
    assert landed.mode == AgentMode.LANDED and landed.reference is None


def test_a_land_command_lands_the_agent_where_it_is_keeping_its_slot() -> None:
    g = guidance()
    landing = dataclasses.replace(command(seq=1), phase=Phase.LAND)
    out = g.update(AgentMode.TRACKING, landing, np.array([12.0, 17.0, 5.0]), DT)
    assert out.mode == AgentMode.LANDING and out.reference is not None
    assert_allclose(out.reference[:3], [12.0, 17.0, 5.0 - RATE * DT], atol=TOL)
    assert_allclose(out.commanded_slot, [11.0, 18.0, 5.5, 0.0], atol=TOL)
    landed = g.update(AgentMode.TRACKING, landing, np.array([12.0, 17.0, 0.01]), DT)
    assert landed.mode == AgentMode.LANDED and landed.reference is None
    hold = dataclasses.replace(command(seq=2), phase=Phase.HOLD)  # a hold is tracked
    assert guidance().update(AgentMode.TRACKING, hold, np.zeros(3), DT).mode \
        == AgentMode.TRACKING


def test_hold_here_holds_where_the_vehicle_is_until_it_tracks_again() -> None:
    g = guidance()
    cmd = command()
    g.update("tracking", cmd, np.zeros(3), 0.01)
    g.hold_here(np.array([1.0, 2.0, 3.0]), 0.5)
    out = g.update("holding", cmd, np.array([1.1, 2.0, 3.0]), 0.01)
    assert out.reference is not None and out.reference.tolist() == [1.0, 2.0, 3.0, 0.5]
    again = g.update("tracking", cmd, np.zeros(3), 0.01)
    assert again.reference is not None and again.reference.tolist() == g.slot(cmd).tolist()
