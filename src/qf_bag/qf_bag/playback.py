"""Timing of a bag replay (``tools/play_bag.py``), without ROS so it is unit-tested.

Two clocks appear here:

* *bag time*: the receive times recorded in the bag [ns since epoch];
* *wall time*: seconds since playback started (``time.monotonic`` in the player).

A message recorded at ``t`` is due at wall time ``(t - first) / rate + k * period``
in loop ``k``, where ``first`` is the bag start plus ``--start-offset`` and
``period`` is the length of one loop in wall time. ``/clock`` (``--clock``) is
published at :data:`CLOCK_RATE` ticks per wall second and shows the bag time being
played, ``first + rate * (wall time within the loop)``, so live tools with
``use_sim_time`` follow the recorded time (it jumps back at each loop, as with
``ros2 bag play --loop``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from qf_core.checks import is_finite_number, positive_number

CLOCK_RATE = 50.0
"""``/clock`` messages per wall second [Hz]."""
MIN_LOOP_PERIOD = 0.1
"""Least wall time of one loop [s], so a one-message bag does not loop flat out."""
DEFAULT_DEPTH = 10
"""History depth of a republishing publisher when the bag records none (rmw reports 0)."""
RELIABLE = 1
"""rmw/rosbags value of reliability RELIABLE."""
TRANSIENT_LOCAL = 1
"""rmw/rosbags value of durability TRANSIENT_LOCAL."""
NS = 1_000_000_000
"""Nanoseconds per second."""

T = TypeVar("T")


class PlaybackError(ValueError):
    """Options that cannot be played (rate, offset, topics)."""


@dataclass(frozen=True)
class PlaybackTiming:
    """When each recorded message is due.

    :param bag_start_ns: receive time of the bag's first message [ns].
    :param bag_end_ns: receive time of its last message [ns].
    :param rate: playback speed, > 0 (2: twice as fast).
    :param start_offset: bag time skipped at the start [s], 0 <= offset <= duration.
    :param loop: replay forever.
    :raises PlaybackError: on a rate or offset out of range.
    """

    bag_start_ns: int
    bag_end_ns: int
    rate: float = 1.0
    start_offset: float = 0.0
    loop: bool = False

    def __post_init__(self) -> None:
        positive_number(self.rate, "rate", PlaybackError)
        if self.bag_end_ns < self.bag_start_ns:
            raise PlaybackError(f"bag ends ({self.bag_end_ns} ns) before it starts "
                                f"({self.bag_start_ns} ns)")
        duration = (self.bag_end_ns - self.bag_start_ns) / NS
        if not (is_finite_number(self.start_offset) and 0 <= self.start_offset <= duration):
            raise PlaybackError(f"start offset: expected 0 to {duration:.3f} s (the bag's "
                                f"duration), found {self.start_offset!r} s")

    @property
    def first_ns(self) -> int:
        """Bag time played first [ns]."""
        return self.bag_start_ns + int(round(self.start_offset * NS))

    @property
    def span(self) -> float:
        """Bag time played per loop [s]."""
        return (self.bag_end_ns - self.first_ns) / NS

    @property
    def loop_period(self) -> float:
        """Wall time of one loop [s]."""
        return max(self.span / self.rate, MIN_LOOP_PERIOD)

    def plays(self, t_ns: int) -> bool:
        """Whether a message recorded at ``t_ns`` is played (not before the offset)."""
        return t_ns >= self.first_ns

    def due(self, t_ns: int, loop_index: int = 0) -> float:
        """Wall time [s since playback start] at which the message recorded at ``t_ns`` is sent."""
        return (t_ns - self.first_ns) / NS / self.rate + loop_index * self.loop_period

    def bag_time_ns(self, wall: float) -> int:
        """Bag time [ns] shown at wall time ``wall`` [s since playback start], held at the end."""
        if self.loop and wall >= 0:
            wall = wall - math.floor(wall / self.loop_period) * self.loop_period
        played = min(max(wall, 0.0) * self.rate, self.span)
        return self.first_ns + int(round(played * NS))


@dataclass(frozen=True)
class ClockTick:
    """A ``/clock`` message: the bag time to publish [ns]."""

    bag_time_ns: int


@dataclass(frozen=True)
class Event(Generic[T]):
    """Something to do at wall time ``due`` [s since playback start]: ``item`` or a clock tick."""

    due: float
    item: T | ClockTick
    loop_index: int = 0


def playback_events(read: Callable[[], Iterable[tuple[int, T]]], timing: PlaybackTiming, *,
                    clock_rate: float | None = None,
                    loops: int | None = None) -> Iterator[Event[T]]:
    """The replay as events in due order: messages and, with ``clock_rate``, clock ticks.

    :param read: returns the bag's ``(t_ns, item)`` in time order; called once per loop.
    :param timing: when messages are due.
    :param clock_rate: ``/clock`` ticks per wall second [Hz]; ``None``: no clock.
    :param loops: how many loops (``None``: one, or forever when ``timing.loop``).
    A tick due at the same time as a message comes first, so the clock never lags
    the data it stamps.
    """
    count: Iterable[int] = (range(loops) if loops is not None
                            else itertools.count() if timing.loop else range(1))
    tick = 1.0 / clock_rate if clock_rate else math.inf
    last_tick = timing.span / timing.rate  # wall time of the last tick of a loop, from its start
    for k in count:
        base = k * timing.loop_period
        j = 0  # next clock tick of this loop
        for t_ns, item in read():
            if not timing.plays(t_ns):
                continue
            due = timing.due(t_ns, k)
            while j * tick <= min(due - base, last_tick) + _TIE:
                yield _tick(timing, base, j, tick, k)
                j += 1
            yield Event(due, item, k)
        while j * tick <= last_tick + _TIE:
            yield _tick(timing, base, j, tick, k)
            j += 1


_TIE = 1e-9
"""Times closer than this are simultaneous [s]."""


def _tick(timing: PlaybackTiming, base: float, j: int, tick: float, loop_index: int) -> Event[Any]:
    """Clock tick ``j`` of the loop starting at wall time ``base``."""
    shown = timing.first_ns + int(round(j * tick * timing.rate * NS))
    return Event(base + j * tick, ClockTick(shown), loop_index)


def wait_time(due: float, now: float) -> float:
    """How long to sleep before an event due at ``due`` when it is ``now`` (wall s); 0 if late."""
    return max(0.0, due - now)


@dataclass(frozen=True)
class QosChoice:
    """QoS of a republishing publisher.

    :ivar reliable: RELIABLE (else BEST_EFFORT).
    :ivar transient_local: TRANSIENT_LOCAL durability (else VOLATILE).
    :ivar depth: KEEP_LAST depth.
    """

    reliable: bool
    transient_local: bool
    depth: int


def choose_qos(offered: Sequence[Any]) -> QosChoice:
    """The publisher QoS for a topic from the QoS its recorded publishers offered.

    ``offered`` are rosbags ``Qos`` entries (``reliability``, ``durability`` and
    ``depth`` with rmw's enum values). A publisher serves every subscriber when it
    is at least as strong as the strongest recorded one: RELIABLE if any was
    reliable, TRANSIENT_LOCAL if any was; depth the largest recorded, else
    :data:`DEFAULT_DEPTH`. No recorded QoS: reliable, volatile, default depth.
    """
    if not offered:
        return QosChoice(True, False, DEFAULT_DEPTH)
    reliable = any(_value(q.reliability) == RELIABLE for q in offered)
    latched = any(_value(q.durability) == TRANSIENT_LOCAL for q in offered)
    depth = max((int(q.depth) for q in offered), default=0)
    return QosChoice(reliable, latched, depth if depth > 0 else DEFAULT_DEPTH)


def _value(policy: Any) -> int:
    """rmw's integer value of a rosbags QoS enum member (or of a plain int)."""
    return int(getattr(policy, "value", policy))


def select_topics(available: Mapping[str, str], requested: Sequence[str] | None) -> list[str]:
    """The topics to play, in sorted order: all of ``available`` or the ``requested`` ones.

    :raises PlaybackError: when a requested topic is not in the bag (the message lists them).
    """
    if not requested:
        return sorted(available)
    missing = [t for t in requested if t not in available]
    if missing:
        raise PlaybackError(f"topics not in the bag: {', '.join(missing)}; the bag has: "
                            f"{', '.join(sorted(available))}")
    return sorted(set(requested))
