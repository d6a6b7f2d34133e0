"""Behaviour of the decision cores' skeleton: a state with its changes, and freshness.

Times are seconds on a simulated node clock; they are exact binary fractions or
compared with a 1e-12 s tolerance.
"""

from __future__ import annotations

import math
from enum import StrEnum

import pytest

from qf_core.state_machine import Change, Freshness, StateMachine

TOL = 1e-12  # [s]


class Light(StrEnum):
    RED = "red"
    GREEN = "green"


# -- StateMachine -------------------------------------------------------------------

def test_initial_state_has_no_entry_time_until_a_change():
    machine = StateMachine(Light.RED)
    assert (machine.state, machine.time_in_state(3.0)) == (Light.RED, None)


def test_move_returns_the_change_with_time_and_reason_and_restarts_the_clock():
    machine = StateMachine(Light.RED)
    change = machine.move(Light.GREEN, 2.0, "timer")
    assert change == Change(Light.RED, Light.GREEN, 2.0, "timer")
    assert machine.state is Light.GREEN
    assert machine.time_in_state(2.5) == pytest.approx(0.5, abs=TOL)


def test_move_to_the_current_state_changes_nothing_and_keeps_counting():
    machine = StateMachine(Light.RED)
    machine.move(Light.GREEN, 2.0)
    assert machine.move(Light.GREEN, 3.0, "again") is None
    assert machine.time_in_state(3.5) == pytest.approx(1.5, abs=TOL)


def test_enter_the_current_state_restarts_its_time_without_a_change():
    machine = StateMachine(Light.RED)
    assert machine.enter(Light.RED, 4.0, "restart") is None
    assert machine.time_in_state(4.25) == pytest.approx(0.25, abs=TOL)
    assert machine.enter(Light.GREEN, 5.0, "go") == Change(Light.RED, Light.GREEN, 5.0, "go")


def test_plain_string_states_compare_with_enum_members():
    machine: StateMachine[str] = StateMachine(Light.RED)
    assert machine.move("red", 1.0) is None
    assert machine.move("relay:quad2", 1.0) == Change(Light.RED, "relay:quad2", 1.0, "")


# -- Freshness ----------------------------------------------------------------------

def test_channel_never_heard_is_stale_with_infinite_age():
    link = Freshness(0.25)
    assert not link.fresh(0.0)
    assert link.age(0.0) == math.inf
    assert link.fresh_for(0.0) is None


def test_channel_is_fresh_up_to_and_including_timeout():
    link = Freshness(0.25)
    link.hear(1.0)
    assert link.fresh(1.25)
    assert not link.fresh(1.25 + 1e-9)
    assert link.age(1.5) == pytest.approx(0.5, abs=TOL)


def test_run_continues_across_gaps_up_to_timeout_and_restarts_after_a_longer_gap():
    link = Freshness(0.25)
    for t in (0.0, 0.25, 0.5):  # gaps of exactly the timeout: one run
        link.hear(t)
    assert link.fresh_for(0.75) == pytest.approx(0.75, abs=TOL)
    assert link.fresh_for(0.76) is None  # stale
    link.hear(1.0)  # gap 0.5 s > timeout: a new run
    assert link.fresh_for(1.125) == pytest.approx(0.125, abs=TOL)
