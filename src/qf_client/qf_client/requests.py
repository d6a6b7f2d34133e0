"""What a script asks of a formation, checked before anything is sent (pure, no rclpy).

The station checks every goal against the mission (speed, clearance, separation,
geofence) and refuses with a reason; here only what no station could read is
refused: a point that is not three finite numbers, a negative speed, a reshape
that names both a shape and offsets. Each check raises :class:`ValueError` saying
what was expected and what was found.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from qf_core.vocabulary import SlotShape

from .outcome import Point3


def point3(values: Sequence[float], what: str = "point") -> Point3:
    """``values`` as a position [m; world frame].

    :raises ValueError: not three finite numbers.
    """
    try:
        x, y, z = (float(v) for v in values)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: expected three numbers (x, y, z) [m], found "
                         f"{values!r}") from None
    if not all(math.isfinite(v) for v in (x, y, z)):
        raise ValueError(f"{what}: expected finite numbers [m], found {values!r}")
    return (x, y, z)


def path(waypoints: Sequence[Sequence[float]]) -> tuple[Point3, ...]:
    """``waypoints`` as positions [m; world frame].

    :raises ValueError: no waypoint, or one that is not three finite numbers.
    """
    points = tuple(point3(p, f"waypoint {k}") for k, p in enumerate(waypoints))
    if not points:
        raise ValueError("follow_path: expected at least one waypoint, found none")
    return points


def at_least(value: float, low: float, what: str, unit: str, *, inclusive: bool = True
             ) -> float:
    """``value`` as a float no less than ``low`` (or more than it, ``inclusive=False``).

    :raises ValueError: below (or at) ``low``, or not a finite number.
    """
    number = float(value)
    ok = number >= low if inclusive else number > low
    if not (math.isfinite(number) and ok):
        bound = ">=" if inclusive else ">"
        raise ValueError(f"{what}: expected a number {bound} {low:g} [{unit}], found {value!r}")
    return number


@dataclass(frozen=True)
class ReshapeRequest:
    """A checked reshape: a named shape with its spacing, or explicit offsets.

    :ivar shape: the named shape; None for ``offsets``.
    :ivar spacing: between neighbouring slots of the shape [m]; 0 with offsets.
    :ivar offsets: one per member in the formation's agent order [m; world frame]; empty
        with a shape.
    :ivar duration: of the transition [s; mission time], > 0.
    """

    shape: SlotShape | None
    spacing: float
    offsets: tuple[Point3, ...]
    duration: float


def reshape_request(shape: SlotShape | str | None, spacing: float,
                    offsets: Sequence[Sequence[float]] | None,
                    duration: float) -> ReshapeRequest:
    """Check a reshape: exactly one of a named shape (with ``spacing`` > 0) or offsets.

    Which shapes a station flies (not ``custom`` or ``mission``, the words it reports) is
    the station's to say: it refuses the others with the list.

    :raises ValueError: both or neither given, an unknown shape, a spacing or duration
        not > 0, an offset that is not three numbers.
    """
    if (shape is None) == (offsets is None):
        raise ValueError("reshape: expected a shape or offsets (one of them), found "
                         + ("both" if shape is not None else "neither"))
    time = at_least(duration, 0.0, "reshape duration", "s", inclusive=False)
    if offsets is not None:
        slots = tuple(point3(o, f"offset {k}") for k, o in enumerate(offsets))
        if not slots:
            raise ValueError("reshape: expected one offset per member, found none")
        return ReshapeRequest(None, 0.0, slots, time)
    try:
        named = SlotShape(str(shape))
    except ValueError:
        raise ValueError(f"reshape: expected a shape among {', '.join(SlotShape)}, "
                         f"found {shape!r}") from None
    return ReshapeRequest(named, at_least(spacing, 0.0, "reshape spacing", "m",
                                          inclusive=False), (), time)
