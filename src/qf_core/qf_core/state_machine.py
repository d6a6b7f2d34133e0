"""The skeleton of qf's decision cores: a state with its changes, and freshness.

The agent's command-source selection (``qf_agent.failover.source_selection``) and the
ground stations' hot-standby arbitration (``qf_ground_station.standby``) are state
machines fed by timestamped messages. What they have in common lives here, so that
each of them keeps only its own decisions.

:class:`StateMachine`
    The current state and the time it was entered; every change of state is a
    :class:`Change` ``(before, after, at, reason)``, for the log and the status.
:class:`Freshness`
    The arrivals on one channel (an uplink, a relayer, a peer's heartbeat). With
    ``heard_at`` the time of the latest arrival, the channel is *fresh* while

    .. math:: now - heard\\_at \\le timeout.

    A *run* is a stretch of arrivals without a gap longer than ``timeout``;
    ``run_start`` is its first arrival, and the channel has been fresh without a
    gap for ``now - run_start`` (the hysteresis before a lost link is trusted again).

Neither reads a clock: every method takes the time, seconds on the node clock.

This module does not import rclpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Generic, TypeVar

__all__ = ["Change", "Freshness", "StateMachine"]

S = TypeVar("S")
"""Type of the states, e.g. a :class:`enum.StrEnum` or a source name."""


@dataclass(frozen=True)
class Change(Generic[S]):
    """One change of state.

    :param before: the state left.
    :param after: the state entered.
    :param at: when [s; node clock].
    :param reason: why, in a few words (for the log and the status).
    """

    before: S
    after: S
    at: float
    reason: str


class StateMachine(Generic[S]):
    """A current state and the time it was entered.

    :param initial: the state before the first change; its entry time is unknown
        (:meth:`time_in_state` is None) until :meth:`move` or :meth:`enter` sets it.
    """

    def __init__(self, initial: S) -> None:
        self._state = initial
        self._entered_at: float | None = None

    @property
    def state(self) -> S:
        """The current state."""
        return self._state

    def time_in_state(self, now: float) -> float | None:
        """``now - entered_at`` [s], None while the entry time is unknown.

        :param now: current time [s; node clock].
        """
        return None if self._entered_at is None else now - self._entered_at

    def move(self, to: S, at: float, reason: str = "") -> Change[S] | None:
        """Go to state ``to`` at time ``at``.

        :param to: the state to be in.
        :param at: when [s; node clock].
        :param reason: why, for the :class:`Change`.
        :return: the change; None when already in ``to``, in which case nothing
            changes and the time in the state keeps counting.
        """
        if to == self._state:
            return None
        return self.enter(to, at, reason)

    def enter(self, to: S, at: float, reason: str = "") -> Change[S] | None:
        """Enter state ``to`` afresh at time ``at``.

        Like :meth:`move`, except that when already in ``to`` the time in the
        state restarts from ``at`` (a re-entry, for example listening again after a
        freeze).

        :param to: the state to be in.
        :param at: when [s; node clock].
        :param reason: why, for the :class:`Change`.
        :return: the change; None when the state stays ``to``.
        """
        before = self._state
        self._state = to
        self._entered_at = at
        return None if to == before else Change(before, to, at, reason)


class Freshness:
    """The arrivals on one channel and whether it is fresh (see the module docstring).

    :param timeout: the channel is stale when nothing arrived for longer than this
        [s]; finite and > 0, checked by the caller's configuration.
    """

    __slots__ = ("_heard_at", "_run_start", "_timeout")

    def __init__(self, timeout: float) -> None:
        self._timeout = float(timeout)
        self._heard_at: float | None = None
        self._run_start: float | None = None

    def hear(self, now: float) -> None:
        """Record an arrival; after a gap longer than ``timeout`` a new run starts.

        :param now: arrival time [s; node clock].
        """
        if not self.fresh(now):
            self._run_start = now
        self._heard_at = now

    def fresh(self, now: float) -> bool:
        """True when the latest arrival is at most ``timeout`` old.

        :param now: current time [s; node clock].
        """
        return self._heard_at is not None and now - self._heard_at <= self._timeout

    def age(self, now: float) -> float:
        """``now - heard_at`` [s]; infinite before the first arrival.

        :param now: current time [s; node clock].
        """
        return math.inf if self._heard_at is None else now - self._heard_at

    def fresh_for(self, now: float) -> float | None:
        """How long the channel has been fresh without a gap: ``now - run_start`` [s].

        :param now: current time [s; node clock].
        :return: the time since the run started; None when the channel is stale.
        """
        if not self.fresh(now) or self._run_start is None:
            return None
        return now - self._run_start
