"""Message stamps as seconds (the clock the logic works in)."""

from __future__ import annotations

from builtin_interfaces.msg import Time


def seconds(stamp: Time) -> float:
    """``builtin_interfaces/Time`` as seconds [s]."""
    return stamp.sec + stamp.nanosec * 1e-9
