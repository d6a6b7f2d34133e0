"""The control rate an agent achieves, the period its law runs at, and overrun (pure, no rclpy).

A loaded machine runs the 100 Hz control loop slower than its timer asks, and a law
designed for 100 Hz is unstable below some rate (:mod:`.control.sampled_stability`,
``f_min``). Three small pieces, fed with the times of the control steps that ran
(seconds on the node clock: sim time in lockstep, where the rate is exact):

:class:`RateWindow`
    The achieved rate over a moving window. With the step times t_1 < … < t_n kept
    (those within ``window`` of the latest, and the last one before them, so that a
    stall longer than the window still counts)::

        f = (n − 1) / (t_n − t_1)   [Hz]

    NaN until the times kept span half the window.
:func:`law_period`
    The period the law is discretised for: the design period T₀ while the achieved
    period 1/f is within ``tolerance`` of it, else 1/f (at most :data:`LONGEST_LAW_PERIOD`),
    changed again only when it drifts by more than ``tolerance``. The law then designs
    its hold for the period that really passes (:meth:`LqrPiController.retime`), not
    for whole multiples of T₀.
:class:`OverrunGuard`
    Below f_min the agent is in *overrun* (``AgentStatus.mode`` ``overrun``): it holds
    its position (where it is when the overrun begins: ``SlotGuidance.hold_here``), and
    once airborne for ``land_after`` in overrun it lands and stays
    landed; one still on the ground does not take off. An overrun that has not begun to
    land ends when the rate is back above ``RECOVER_RATIO · f_min`` for
    :data:`RECOVER_HOLD`::

        held ──f < f_min──▶ holding ──airborne land_after──▶ landing (to the end)
          ◀──f ≥ 1.25 f_min for 2 s──┘
"""

from __future__ import annotations

import math
from collections import deque
from enum import StrEnum
from typing import Final

from qf_core.checks import positive_number
from qf_core.state_machine import Change, StateMachine
from qf_core.vocabulary import AgentMode

__all__ = ["LONGEST_LAW_PERIOD", "RECOVER_HOLD", "RECOVER_RATIO", "RETIME_TOLERANCE",
           "OverrunGuard", "RateState", "RateWindow", "law_period"]

RETIME_TOLERANCE: Final = 0.1
"""Relative drift of the achieved period [-] that discretises the law again."""
LONGEST_LAW_PERIOD: Final = 1.0
"""Longest period [s] the law is discretised for (a stalled loop: nothing is stable there)."""
RECOVER_RATIO: Final = 1.25
"""An overrun ends above this times the minimum stable rate [-] ..."""
RECOVER_HOLD: Final = 2.0
"""... held for this long [s; node clock]."""

_SEVERITY: Final = {AgentMode.TRACKING: 0, AgentMode.HOLDING: 1, AgentMode.LANDING: 2}


class RateWindow:
    """The achieved control rate over the last ``window`` seconds (module docstring).

    :param window: the window [s], > 0.
    :raises ValueError: on a window that is not finite and > 0.
    """

    def __init__(self, window: float) -> None:
        self.window = positive_number(window, "rate window")
        self._times: deque[float] = deque()

    def add(self, t: float) -> None:
        """A control step ran at ``t`` [s; node clock] (not before the previous one)."""
        times = self._times
        times.append(t)
        start = t - self.window
        while len(times) > 2 and times[1] <= start:
            times.popleft()

    def reset(self) -> None:
        """Forget the steps so far (the loop stopped for a known reason: odometry lost)."""
        self._times.clear()

    @property
    def rate(self) -> float:
        """f = (n − 1) / (t_n − t_1) [Hz]; NaN while the steps span under half the window."""
        times = self._times
        if len(times) < 2:
            return math.nan
        span = times[-1] - times[0]
        return (len(times) - 1) / span if span >= 0.5 * self.window else math.nan


def law_period(rate: float, design: float, current: float,
               tolerance: float = RETIME_TOLERANCE) -> float:
    """The period [s] to discretise the law for, at the achieved ``rate`` [Hz].

    :param rate: f [Hz]; NaN (not known yet) keeps ``current``.
    :param design: T₀, the design period [s].
    :param current: the period the law runs at now [s].
    :param tolerance: the relative drift that changes it.
    :return: T₀ while 1/f <= (1 + tolerance) T₀; else 1/f (at most
        :data:`LONGEST_LAW_PERIOD`) once it differs from ``current`` by more than
        ``tolerance``; else ``current``.
    """
    if not rate > 0.0:  # NaN: not measured yet
        return current
    achieved = 1.0 / rate
    if achieved <= design * (1.0 + tolerance):
        return design
    target = min(achieved, LONGEST_LAW_PERIOD)
    return target if abs(target / current - 1.0) > tolerance else current


class RateState(StrEnum):
    """Where an agent stands with its control rate (:class:`OverrunGuard`)."""

    HELD = "held"
    """The rate is at or above the minimum stable rate (or not known yet)."""
    HOLDING = "holding"
    """Overrun: holding position."""
    LANDING = "landing"
    """Overrun for ``land_after`` while airborne: landing, for the rest of the run."""


class OverrunGuard:
    """Overrun below the minimum stable rate: hold, then land (module docstring).

    :param min_stable_rate: f_min [Hz] (:attr:`StabilityBound.min_stable_rate`).
    :param land_after: time in overrun, airborne, after which the agent lands [s].
    :raises ValueError: on a rate or time that is not finite and > 0.
    """

    def __init__(self, min_stable_rate: float, land_after: float) -> None:
        self.min_stable_rate = positive_number(min_stable_rate, "min_stable_rate")
        self.land_after = positive_number(land_after, "overrun land timeout")
        self._machine: StateMachine[RateState] = StateMachine(RateState.HELD)
        self._airborne_since: float | None = None  # in this overrun
        self._good_since: float | None = None  # the rate back above the recovery rate

    @property
    def state(self) -> RateState:
        """The current :class:`RateState`."""
        return self._machine.state

    @property
    def overrun(self) -> bool:
        """Whether the agent is in overrun (holding or landing)."""
        return self._machine.state != RateState.HELD

    def update(self, rate: float, airborne: bool, now: float) -> Change[RateState] | None:
        """Take the achieved rate at ``now``; the change of state made, if any.

        :param rate: f [Hz] (:attr:`RateWindow.rate`); NaN changes nothing.
        :param airborne: whether the vehicle flies (a command is in use, not waiting
            on the ground): the land timer runs only then.
        :param now: [s; node clock].
        """
        state, f_min = self._machine.state, self.min_stable_rate
        if math.isnan(rate) or state == RateState.LANDING:
            return None
        if state == RateState.HELD:
            if rate >= f_min:
                return None
            self._good_since = None
            self._airborne_since = now if airborne else None
            return self._machine.move(
                RateState.HOLDING, now, f"control rate {rate:.1f} Hz below {f_min:.1f} Hz, "
                "the lowest its design is stable at")
        if airborne and self._airborne_since is None:
            self._airborne_since = now
        if self._airborne_since is not None and now - self._airborne_since >= self.land_after:
            return self._machine.move(
                RateState.LANDING, now, f"control rate {rate:.1f} Hz still below "
                f"{f_min:.1f} Hz after {self.land_after:g} s")
        if rate < RECOVER_RATIO * f_min:
            self._good_since = None
            return None
        self._good_since = now if self._good_since is None else self._good_since
        if now - self._good_since < RECOVER_HOLD:
            return None
        return self._machine.move(RateState.HELD, now, f"control rate {rate:.1f} Hz, at "
                                  f"least {RECOVER_RATIO:g} x {f_min:.1f} Hz for "
                                  f"{RECOVER_HOLD:g} s")

    def mode(self, selected: AgentMode, on_ground: bool = False) -> AgentMode:
        """The mode guidance flies: ``selected`` (the source selection's), or in overrun
        the more careful of it and the guard's (holding < landing); a vehicle still on
        the ground (``on_ground``: it has not taken off) waits there, so nothing takes off
        in overrun."""
        state = self._machine.state
        if state == RateState.HELD or selected == AgentMode.WAITING:
            return selected
        if on_ground and state == RateState.HOLDING:
            return AgentMode.WAITING
        guard = AgentMode.HOLDING if state == RateState.HOLDING else AgentMode.LANDING
        return guard if _SEVERITY.get(guard, 0) > _SEVERITY.get(selected, 0) else selected
