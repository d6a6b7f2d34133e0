"""A run's faults as events in mission time: when each begins, ends or acts again (pure).

A mission's fault (:class:`~qf_mission.model.Fault`) is applied by the run at its
edges, each an :class:`FaultEvent` at a mission time [s]:

* ``begin`` at ``at``, for every fault;
* ``end`` at ``until`` (``at + duration``), for a ``cut_uplink`` or ``cut_relay``
  with a duration: the link is restored;
* ``restart`` at ``until`` (``at + restart_after``), for a ``kill`` with a
  ``restart_after``: its process is started again;
* ``reapply``, not from the mission file: the run hands a restarted station the
  uplink cuts in force, and tries again later while the station refuses them
  (:attr:`FaultEvent.attempt` counts the tries before).

A :class:`FaultSchedule` keeps the events not applied yet in time order (events
of one time in the order they were pushed) and hands out those that are due.
The run may schedule faults of its own kinds with them (a multi-host run's pulled
links), so events and schedules are generic in the fault they carry.

This module does not import rclpy.
"""

from __future__ import annotations

import bisect
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from enum import StrEnum
from typing import Generic, TypeVar

from qf_mission.model import Fault, FaultKind

F = TypeVar("F")
"""The fault an event carries: a mission's :class:`Fault`, or one of the run's own kinds."""
F_co = TypeVar("F_co", covariant=True)
"""The same, for the events themselves, which are frozen: an event of a ``Fault`` is also
an event of ``Fault | OtherKind``."""

LINK_CUTS = (FaultKind.CUT_UPLINK, FaultKind.CUT_RELAY)
"""Fault kinds that cut a link; with a duration, the link is restored at their end."""


class FaultEdge(StrEnum):
    """Where in its life a fault acts."""

    BEGIN = "begin"
    """The fault starts: the link is cut, the process killed or stopped, the station restarted."""
    END = "end"
    """A timed link cut is over: the link is restored."""
    RESTART = "restart"
    """A killed process is started again (``restart_after``)."""
    REAPPLY = "reapply"
    """A restarted station is handed the uplink cuts in force again."""


@dataclass(frozen=True)
class FaultEvent(Generic[F_co]):
    """One edge of one fault.

    :ivar time: when it is applied [s; mission time].
    :ivar edge: which edge.
    :ivar fault: the fault.
    :ivar attempt: a ``reapply``: how many tries came before it (0 for the first).
    """

    time: float
    edge: FaultEdge
    fault: F_co
    attempt: int = 0

    @property
    def label(self) -> str:
        """The edge as the run's fault lines name it: ``begin``, ..., ``reapply``,
        then ``reapply:1``, ``reapply:2``, ... for the tries after the first."""
        if self.edge == FaultEdge.REAPPLY and self.attempt:
            return f"{self.edge}:{self.attempt}"
        return str(self.edge)


class FaultSchedule(Generic[F]):
    """The events not applied yet, earliest first; events of one time in push order.

    :param events: the first events, pushed in their order.
    """

    def __init__(self, events: Iterable[FaultEvent[F]] = ()) -> None:
        self._events: list[FaultEvent[F]] = []
        for event in events:
            self.push(event)

    def push(self, event: FaultEvent[F]) -> None:
        """Add ``event``, after every event of its time or earlier."""
        bisect.insort_right(self._events, event, key=_time)

    def pop_due(self, now: float) -> FaultEvent[F] | None:
        """Remove and return the earliest event if it is due at ``now`` [s; mission time]
        (its time <= ``now``), else None."""
        if self._events and self._events[0].time <= now:
            return self._events.pop(0)
        return None

    def __iter__(self) -> Iterator[FaultEvent[F]]:
        """The events in the order they will be applied."""
        return iter(list(self._events))

    def __len__(self) -> int:
        return len(self._events)


def fault_events(faults: Iterable[Fault]) -> list[FaultEvent[Fault]]:
    """The events of a mission's faults (module docstring), fault by fault in the
    order given: its ``begin``, then its ``end`` or ``restart`` when it has one.

    :param faults: the faults, e.g. :attr:`~qf_mission.model.Mission.faults`.
    """
    events: list[FaultEvent[Fault]] = []
    for fault in faults:
        events.append(FaultEvent(fault.at, FaultEdge.BEGIN, fault))
        if fault.duration is not None and fault.kind in LINK_CUTS:
            events.append(FaultEvent(fault.until, FaultEdge.END, fault))
        if fault.kind == FaultKind.KILL and fault.restart_after is not None:
            events.append(FaultEvent(fault.until, FaultEdge.RESTART, fault))
    return events


def _time(event: FaultEvent[F]) -> float:
    return event.time
