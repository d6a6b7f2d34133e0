"""The volume a mission may fly in: a box or a cylinder, the ground and a ceiling (pure).

A :class:`Geofence` is a horizontal shape (:class:`~qf_core.vocabulary.FenceShape`)
between the ground ``floor`` (z = 0 by default) and a ``ceiling`` [m; world ENU, z up]:

* ``box``: ``x_min ≤ x ≤ x_max`` and ``y_min ≤ y ≤ y_max``;
* ``cylinder``: ``(x − x_c)² + (y − y_c)² ≤ radius²``.

The planner refuses plans whose slots leave it, an agent clamps its commanded slot
into it (:meth:`Geofence.clamp`) and a plant whose state leaves it goes to its
failsafe. Nodes receive it as three parameters (:meth:`Geofence.parameters`,
:func:`fence_from_parameters`): ``geofence_shape`` (``none``, ``box``,
``cylinder``), ``geofence_bounds`` (the numbers of the shape above) and
``geofence_ceiling`` [m].

This module does not import rclpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qf_core.checks import finite_vector
from qf_core.vocabulary import FenceShape

FloatArray = NDArray[np.float64]

_BOUNDS_LENGTH = {FenceShape.BOX: 4, FenceShape.CYLINDER: 3}


class GeofenceError(ValueError):
    """A geofence that cannot be built (wrong shape, bounds or ceiling)."""


@dataclass(frozen=True)
class Geofence:
    """A box or cylinder between ``floor`` and ``ceiling``.

    :param shape: ``box`` or ``cylinder``.
    :param bounds: box ``(x_min, x_max, y_min, y_max)``, cylinder
        ``(x_centre, y_centre, radius)`` [m; world].
    :param ceiling: highest allowed z [m; world], above ``floor``.
    :param floor: lowest allowed z, the ground [m; world].
    :raises GeofenceError: on an unknown shape, the wrong number of bounds, a
        non-finite value, an empty box, a radius <= 0 or a ceiling not above the floor.
    """

    shape: FenceShape
    bounds: tuple[float, ...]
    ceiling: float
    floor: float = 0.0

    def __post_init__(self) -> None:
        if self.shape not in _BOUNDS_LENGTH:
            raise GeofenceError(f"geofence shape: expected box or cylinder, found {self.shape!r}")
        length = _BOUNDS_LENGTH[FenceShape(self.shape)]
        bounds = finite_vector(self.bounds, length, f"{self.shape} bounds", GeofenceError)
        object.__setattr__(self, "bounds", tuple(float(b) for b in bounds))
        values = finite_vector([self.ceiling, self.floor], 2, "ceiling and floor", GeofenceError)
        if values[0] <= values[1]:
            raise GeofenceError(f"geofence: expected a ceiling above the floor {values[1]:g} m, "
                                f"found {values[0]:g} m")
        if self.shape == FenceShape.BOX and not (bounds[0] < bounds[1] and bounds[2] < bounds[3]):
            raise GeofenceError(f"box: expected x_min < x_max and y_min < y_max, found "
                                f"{bounds.tolist()}")
        if self.shape == FenceShape.CYLINDER and bounds[2] <= 0.0:
            raise GeofenceError(f"cylinder: expected a radius > 0, found {bounds[2]:g} m")

    def contains(self, position: ArrayLike, tolerance: float = 1e-9) -> bool:
        """Whether ``position`` [m; world], shape (3,), is inside (boundary included)."""
        x, y, z = (float(v) for v in np.asarray(position, dtype=float)[:3])
        if not (self.floor - tolerance <= z <= self.ceiling + tolerance):
            return False
        b = self.bounds
        if self.shape == FenceShape.BOX:
            return (b[0] - tolerance <= x <= b[1] + tolerance
                    and b[2] - tolerance <= y <= b[3] + tolerance)
        return math.hypot(x - b[0], y - b[1]) <= b[2] + tolerance

    def clamp(self, position: ArrayLike) -> FloatArray:
        """The point of the fence nearest ``position`` (itself when inside).

        z is clipped to ``[floor, ceiling]``; x, y to the box, or moved radially onto
        the cylinder's wall.

        :param position: [x, y, z] [m; world], shape (3,).
        :return: the clamped position, shape (3,), a new array.
        """
        p = np.array(position, dtype=float)[:3]
        p[2] = min(max(p[2], self.floor), self.ceiling)
        b = self.bounds
        if self.shape == FenceShape.BOX:
            p[0] = min(max(p[0], b[0]), b[1])
            p[1] = min(max(p[1], b[2]), b[3])
        else:
            dx, dy = p[0] - b[0], p[1] - b[1]
            distance = math.hypot(dx, dy)
            if distance > b[2]:
                p[0], p[1] = b[0] + dx * b[2] / distance, b[1] + dy * b[2] / distance
        return p

    def describe(self) -> str:
        """Short text for messages, e.g. ``box x [-50, 50] y [-50, 50] m, ceiling 40 m``."""
        b = self.bounds
        if self.shape == FenceShape.BOX:
            horizontal = f"box x [{b[0]:g}, {b[1]:g}] y [{b[2]:g}, {b[3]:g}] m"
        else:
            horizontal = f"cylinder centre ({b[0]:g}, {b[1]:g}) radius {b[2]:g} m"
        return f"{horizontal}, ceiling {self.ceiling:g} m"

    def parameters(self) -> dict[str, object]:
        """The node parameters that carry this fence (``geofence_*``)."""
        return {"geofence_shape": str(self.shape), "geofence_bounds": list(self.bounds),
                "geofence_ceiling": self.ceiling}


NO_FENCE_PARAMETERS: dict[str, object] = {"geofence_shape": str(FenceShape.NONE)}
"""Parameters of a node without a fence (bounds and ceiling keep their defaults)."""


def fence_from_parameters(shape: str, bounds: Sequence[float], ceiling: float,
                          floor: float = 0.0) -> Geofence | None:
    """The fence the ``geofence_*`` parameters describe; None for shape ``none``.

    :raises GeofenceError: on an unknown shape or bounds that do not fit it.
    """
    if shape == FenceShape.NONE:
        return None
    if shape not in (FenceShape.BOX, FenceShape.CYLINDER):
        raise GeofenceError(f"geofence_shape: expected one of {', '.join(FenceShape)}, "
                            f"found {shape!r}")
    return Geofence(FenceShape(shape), tuple(bounds), ceiling, floor)
