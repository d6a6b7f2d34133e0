"""The achieved control rate, the period the law runs at, and overrun (qf_agent.rate_guard)."""

from __future__ import annotations

import math

import pytest

from qf_agent.rate_guard import (
    LONGEST_LAW_PERIOD,
    RECOVER_HOLD,
    RECOVER_RATIO,
    OverrunGuard,
    RateState,
    RateWindow,
    law_period,
)
from qf_core.vocabulary import AgentMode

F_MIN = 17.2  # [Hz]


def stepped(window: RateWindow, start: float, period: float, count: int) -> float:
    """Add ``count`` steps ``period`` apart from ``start``; the time of the last."""
    t = start
    for k in range(count):
        t = start + k * period
        window.add(t)
    return t


def test_the_window_gives_the_steps_per_second_over_its_length() -> None:
    window = RateWindow(1.0)
    stepped(window, 0.0, 0.01, 300)
    assert window.rate == pytest.approx(100.0)
    stepped(window, 3.0, 0.04, 50)  # slower now: only the last second counts
    assert window.rate == pytest.approx(25.0, rel=0.03)


def test_the_rate_is_unknown_until_the_steps_span_half_the_window() -> None:
    window = RateWindow(1.0)
    assert math.isnan(window.rate)
    stepped(window, 0.0, 0.01, 40)
    assert math.isnan(window.rate)
    window.add(0.5)
    assert window.rate == pytest.approx(40 / 0.5)  # 41 steps, 40 periods in 0.5 s
    window.reset()
    assert math.isnan(window.rate)


def test_a_stall_longer_than_the_window_is_a_rate_of_one_step_over_the_stall() -> None:
    window = RateWindow(1.0)
    stepped(window, 0.0, 0.01, 200)
    window.add(1.99 + 3.0)
    assert window.rate == pytest.approx(1 / 3.0)


def test_a_window_that_is_not_positive_is_refused() -> None:
    with pytest.raises(ValueError, match="rate window"):
        RateWindow(0.0)


@pytest.mark.parametrize(("rate", "current", "expected"), [
    (math.nan, 0.01, 0.01),        # not measured yet: as it is
    (95.0, 0.01, 0.01),            # within 10 % of the design
    (95.0, 0.02, 0.01),            # back within 10 %: the design period again
    (50.0, 0.01, 0.02),            # drifted: the period achieved
    (48.0, 0.02, 0.02),            # 4 % from the current one: kept
    (40.0, 0.02, 0.025),           # 25 % from it: the period achieved
    (0.2, 0.02, LONGEST_LAW_PERIOD),
])
def test_the_law_runs_at_the_design_period_until_the_achieved_one_drifts(
        rate: float, current: float, expected: float) -> None:
    assert law_period(rate, 0.01, current) == pytest.approx(expected)


def test_below_the_stable_rate_the_guard_holds_then_lands_for_good() -> None:
    guard = OverrunGuard(F_MIN, land_after=5.0)
    assert guard.update(100.0, True, 0.0) is None and not guard.overrun
    change = guard.update(12.0, True, 1.0)
    assert change is not None and change.after == RateState.HOLDING
    assert "12.0 Hz below 17.2 Hz" in change.reason
    assert guard.mode(AgentMode.TRACKING) == AgentMode.HOLDING
    assert guard.update(12.0, True, 5.9) is None
    landing = guard.update(12.0, True, 6.0)
    assert landing is not None and landing.after == RateState.LANDING
    for t in (7.0, 8.0, 20.0):  # the rate back: it lands all the same
        assert guard.update(100.0, True, t) is None
    assert guard.mode(AgentMode.TRACKING) == AgentMode.LANDING
    assert guard.mode(AgentMode.WAITING) == AgentMode.WAITING


def test_an_overrun_ends_when_the_rate_is_back_with_margin_for_a_while() -> None:
    guard = OverrunGuard(F_MIN, land_after=60.0)
    guard.update(10.0, True, 0.0)
    assert guard.update(F_MIN * 1.1, True, 1.0) is None  # above f_min, not with the margin
    assert guard.update(RECOVER_RATIO * F_MIN, True, 2.0) is None
    assert guard.update(RECOVER_RATIO * F_MIN, True, 2.0 + 0.9 * RECOVER_HOLD) is None
    change = guard.update(RECOVER_RATIO * F_MIN, True, 2.0 + RECOVER_HOLD)
    assert change is not None and change.after == RateState.HELD
    assert guard.mode(AgentMode.TRACKING) == AgentMode.TRACKING


def test_on_the_ground_an_overrun_does_not_take_off_and_does_not_land() -> None:
    guard = OverrunGuard(F_MIN, land_after=5.0)
    guard.update(10.0, False, 0.0)
    assert guard.update(10.0, False, 30.0) is None and guard.state == RateState.HOLDING
    assert guard.mode(AgentMode.WAITING) == AgentMode.WAITING
    assert guard.mode(AgentMode.TRACKING, on_ground=True) == AgentMode.WAITING
    assert guard.update(10.0, True, 31.0) is None  # airborne from 31 s: lands at 36 s
    assert guard.update(10.0, True, 36.0) is not None and guard.state == RateState.LANDING


def test_the_guard_keeps_the_more_careful_of_its_mode_and_the_selected_one() -> None:
    guard = OverrunGuard(F_MIN, land_after=5.0)
    guard.update(10.0, True, 0.0)
    assert guard.mode(AgentMode.HOLDING) == AgentMode.HOLDING
    assert guard.mode(AgentMode.LANDING) == AgentMode.LANDING
    assert guard.update(math.nan, True, 1.0) is None  # not measured: nothing changes
