"""Boundary checks shared by every qf package: finite numbers and vector shapes.

Messages say what was expected and what was found, python-control style:
``position: expected shape (3,) but found (2,)``. Each caller names the
exception class of its own domain (a subclass of ``ValueError``).

This module does not import rclpy.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

MAX_POSITION: Final = 1.0e5  # [m] beyond it no position of a quadcopter of a mission is real


def position_problem(position: ArrayLike, name: str = "position") -> str | None:
    """Why a received position [m; world] is refused (non-finite or beyond
    :data:`MAX_POSITION` on an axis), or None."""
    p = np.asarray(position, dtype=float)
    if not np.all(np.isfinite(p)):
        return f"{name} {p.tolist()} is not finite"
    if np.max(np.abs(p)) > MAX_POSITION:
        return f"{name} {p.tolist()} m is beyond ±{MAX_POSITION:g} m"
    return None


def is_finite_number(value: object) -> bool:
    """True for an int or float (not a bool) that is neither NaN nor infinite."""
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def finite_number(value: object, name: str, error: type[ValueError] = ValueError) -> float:
    """Return ``value`` as a float, or raise ``error`` naming ``name`` and what was found."""
    if not is_finite_number(value):
        raise error(f"{name} must be a finite number but found {value!r}")
    return float(value)  # type: ignore[arg-type]


def positive_number(value: object, name: str, error: type[ValueError] = ValueError) -> float:
    """Return ``value`` as a float > 0, or raise ``error`` naming ``name``."""
    number = finite_number(value, name, error)
    if number <= 0.0:
        raise error(f"{name} must be strictly positive but found {value!r}")
    return number


def finite_vector(value: ArrayLike, length: int, name: str,
                  error: type[ValueError] = ValueError) -> FloatArray:
    """Return ``value`` as a finite float vector of shape ``(length,)``.

    :param value: anything numpy converts to floats.
    :param length: the expected number of entries.
    :param name: what the vector is, for the message.
    :param error: the exception class to raise (a ``ValueError`` subclass).
    :raises error: when ``value`` is not numeric, has another shape, or has a NaN
        or infinite entry (the message lists the bad indices).
    """
    try:
        vector = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as cause:
        raise error(f"{name} must be numeric: {cause}") from None
    if vector.shape != (length,):
        raise error(f"{name}: expected shape ({length},) but found {vector.shape}")
    finite = np.isfinite(vector)
    if not finite.all():
        bad = np.flatnonzero(~finite).tolist()
        raise error(f"{name} must be finite but found {vector.tolist()} (non-finite at {bad})")
    return vector


def all_finite(values: ArrayLike) -> bool:
    """True when every entry of ``values`` is a finite number."""
    return bool(np.all(np.isfinite(np.asarray(values, dtype=float))))
