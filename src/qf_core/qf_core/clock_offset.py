"""Clocks of other hosts: a host's own offset, and remote stamps mapped to the local clock.

On one machine every node reads one clock, so a message's ``header.stamp`` and
the receiver's "now" can be compared directly. Across hosts the clocks differ by
an offset (NTP keeps it to milliseconds, a host without time sync may be seconds
off), and every check that ages a message by its stamp goes wrong by that
offset: a relayed command or a replay window of 0.5-2 s refuses good messages, or
accepts old ones, under a skew of 2 s.

qf estimates the offset of each remote clock from the messages themselves
(:class:`ClockOffsets`) and maps every remote stamp to the receiver's clock
before any check reads it. For each sender (a station, by name) the receiver
keeps

.. math:: \\hat o = \\min_{k \\in W} (a_k - s_k)

over the samples k of the last ``horizon`` seconds, ``a_k`` the arrival time
[s; receiver's clock] and ``s_k`` the stamp [s; sender's clock]. Since
``a_k - s_k = o + d_k`` with the true offset ``o`` and the delay ``d_k >= 0``,
the minimum is ``o`` plus the smallest delay seen (the fastest delivery). The
mapped stamp ``s + \\hat o`` is on the receiver's clock, and the age
``a - (s + \\hat o)`` is the delay beyond the fastest delivery: a relayed or
replayed message, which arrives late, shows its lateness whatever the offset.
A stale message cannot lower the minimum, so it cannot hide its own age.

A sample with ``|a - s| > max_offset`` is not taken (it is refused, mapped by the
estimate so far): a clock further off than that is a fault, not a skew. A
sender's estimate survives its silence (the window is counted from its newest
sample), so a link that comes back is judged by the offset learnt before.

The offset of the host's *own* clock, for tests of skew on one machine
(``tools/run_multihost.py --clock-offset``), comes from the environment variable
:data:`CLOCK_OFFSET_ENV` (:func:`own_offset`); :mod:`qf_lockstep.node_clock`
applies it to the nodes' clocks.

This module does not import rclpy. Times are seconds.
"""

from __future__ import annotations

import math
import os
from collections import deque
from collections.abc import Mapping
from typing import Final

__all__ = ["CLOCK_OFFSET_ENV", "MAX_OFFSET", "ClockOffsets", "own_offset"]

CLOCK_OFFSET_ENV: Final = "QF_CLOCK_OFFSET"
"""Seconds the clocks of this host's nodes run ahead of the machine's clock (tests)."""
MAX_OFFSET: Final = 30.0
"""Largest accepted own clock offset [s]."""


def own_offset(environ: Mapping[str, str] | None = None) -> float:
    """The host's clock offset from :data:`CLOCK_OFFSET_ENV` [s]; 0 when unset.

    :raises ValueError: naming the variable, when it is not a number within
        ``±MAX_OFFSET``.
    """
    text = (os.environ if environ is None else environ).get(CLOCK_OFFSET_ENV, "").strip()
    if not text:
        return 0.0
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and abs(value) <= MAX_OFFSET):
        raise ValueError(f"{CLOCK_OFFSET_ENV}: expected seconds within ±{MAX_OFFSET:g}, "
                         f"found {text!r}")
    return value


class ClockOffsets:
    """Offsets of remote clocks against this one, by sender (see the module docstring).

    :param max_offset: samples with ``|arrival - stamp|`` above this are not taken [s].
    :param horizon: the minimum is over the samples of this many seconds before a
        sender's newest sample [s].
    :raises ValueError: when a value is not a finite number > 0.
    """

    def __init__(self, max_offset: float, horizon: float) -> None:
        for name, value in (("max_offset", max_offset), ("horizon", horizon)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"ClockOffsets.{name}: expected a number > 0 but found "
                                 f"{value!r}")
        self.max_offset, self.horizon = max_offset, horizon
        # per sender: (arrival, arrival - stamp), arrival ascending, offsets ascending
        # (a monotonic queue: its first entry is the window's minimum)
        self._samples: dict[str, deque[tuple[float, float]]] = {}

    def hear(self, sender: str, stamp: float, arrival: float) -> None:
        """Take one message of ``sender`` stamped ``stamp`` that arrived at ``arrival`` [s]."""
        sample = arrival - stamp
        if not (math.isfinite(sample) and abs(sample) <= self.max_offset):
            return
        queue = self._samples.setdefault(sender, deque())
        while queue and queue[-1][1] >= sample:
            queue.pop()
        queue.append((arrival, sample))
        while queue[0][0] < arrival - self.horizon:
            queue.popleft()

    def offset(self, sender: str) -> float:
        """The estimated offset of ``sender``'s clock [s]: add it to its stamps; 0 unknown."""
        queue = self._samples.get(sender)
        return queue[0][1] if queue else 0.0

    def local(self, sender: str, stamp: float) -> float:
        """``stamp`` of ``sender`` on this clock [s]."""
        return stamp + self.offset(sender)
