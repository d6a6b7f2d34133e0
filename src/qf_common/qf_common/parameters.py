"""Parameter-descriptor ranges shared by every qf node."""

from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange


def float_range(low: float, high: float) -> list[FloatingPointRange]:
    """``floating_point_range`` of a descriptor: ``low <= value <= high``, any step."""
    return [FloatingPointRange(from_value=low, to_value=high, step=0.0)]


def int_range(low: int, high: int) -> list[IntegerRange]:
    """``integer_range`` of a descriptor: ``low <= value <= high``."""
    return [IntegerRange(from_value=low, to_value=high, step=1)]
