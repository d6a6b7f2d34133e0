"""Every time conversion of qf, in one place: message stamps, seconds and nanoseconds.

Sim time and the wall clock are both carried as ``builtin_interfaces/Time``
(``sec`` + ``nanosec``); the logic works in seconds [s] (floats) and lockstep in
integer nanoseconds [ns], which are exact (a 10 ms step is 10_000_000 ns).
"""

from __future__ import annotations

from typing import Final

from builtin_interfaces.msg import Time

NS_PER_S: Final = 1_000_000_000
"""Nanoseconds in a second."""


def seconds(stamp: Time) -> float:
    """``builtin_interfaces/Time`` as seconds [s]."""
    return stamp.sec + stamp.nanosec * 1e-9


def nanoseconds(stamp: Time) -> int:
    """``builtin_interfaces/Time`` as integer nanoseconds [ns] (sim time is exact)."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def time_of(ns: int) -> Time:
    """Integer nanoseconds [ns] as ``builtin_interfaces/Time``."""
    return Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)

