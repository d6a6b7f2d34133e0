"""Run-time separation between quadcopters of a formation (pure, no rclpy).

The planner checks the commanded slots only; at run time a quadcopter can still
come close to a neighbour (a bad command, a lagging neighbour, a gust). The guard
watches the distance d to the nearest neighbour heard from
(:class:`~qf_agent.neighbours.NearestNeighbour`, the statuses of
``watch_namespaces``) and chooses to **hold position**:

* it engages when ``d < min_separation``: the tracked reference becomes the
  position where it engaged (with the commanded yaw), so the vehicle stops there;
* while engaged, a commanded slot that lies at least ``min_separation +
  hysteresis`` from the neighbour, in a direction away from it
  (``(slot − p) · (p − p_neighbour) > 0``), is followed again, so two vehicles
  holding in front of each other are not stuck;
* it releases when ``d > min_separation + hysteresis``.

Holding was chosen over climbing: the stations keep the formations apart in
height, and a climb could take a vehicle into the other formation's band or
through the geofence ceiling. ``min_separation = 0`` turns the guard off.
Positions are [m; world ENU].
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from qf_core.checks import finite_number

FloatArray = NDArray[np.float64]


class GuardOutput(NamedTuple):
    """What to track after the guard (a named tuple: built every period, cheaply).

    :param reference: [x, y, z, ψ] to track [m; world, rad], shape (4,).
    :param holding: True while the guard is engaged.
    """

    reference: FloatArray
    holding: bool


class SeparationGuard:
    """Hold position while the nearest neighbour is closer than ``min_separation``.

    :param min_separation: distance that engages the guard [m], >= 0 (0: off).
    :param hysteresis: extra distance before it releases [m], >= 0.
    :raises ValueError: on a negative or non-finite distance.
    """

    def __init__(self, min_separation: float, hysteresis: float) -> None:
        self.min_separation = finite_number(min_separation, "min_separation")
        self.hysteresis = finite_number(hysteresis, "separation hysteresis")
        if self.min_separation < 0.0 or self.hysteresis < 0.0:
            raise ValueError(f"min_separation and hysteresis must be >= 0 but found "
                             f"{self.min_separation} and {self.hysteresis}")
        self._hold: FloatArray | None = None

    @property
    def enabled(self) -> bool:
        """False when ``min_separation`` is 0."""
        return self.min_separation > 0.0

    @property
    def holding(self) -> bool:
        """True while engaged."""
        return self._hold is not None

    @property
    def release_distance(self) -> float:
        """``min_separation + hysteresis`` [m]."""
        return self.min_separation + self.hysteresis

    def reset(self) -> None:
        """Release (e.g. when the law stops: waiting, landing, landed)."""
        self._hold = None

    def update(self, reference: FloatArray, position: FloatArray,
               neighbour: FloatArray | None) -> GuardOutput:
        """The reference to track this period.

        :param reference: commanded [x, y, z, ψ] [m; world, rad], shape (4,).
        :param position: own measured position [m; world], shape (3,).
        :param neighbour: the nearest fresh neighbour's position [m; world], shape
            (3,), or None when none is known (the guard releases).
        :return: the reference and whether the guard holds.
        """
        if not self.enabled or neighbour is None:
            self._hold = None
            return GuardOutput(reference, False)
        here, there = position[:3].tolist(), neighbour[:3].tolist()
        distance = math.dist(here, there)
        if self._hold is None and distance < self.min_separation:
            self._hold = np.array([*here, reference[3]], dtype=float)
        elif self._hold is not None and distance > self.release_distance:
            self._hold = None
        if self._hold is None:
            return GuardOutput(reference, False)
        slot = reference[:3].tolist()
        slot_distance = math.dist(slot, there)
        # (slot − p) · (p − p_neighbour) > 0: the slot lies away from the neighbour
        heading_away = sum((s - h) * (h - t) for s, h, t in zip(slot, here, there)) > 0.0
        if slot_distance >= self.release_distance and heading_away:
            return GuardOutput(reference, True)  # the slot leads away: follow it
        held = self._hold.copy()
        held[3] = reference[3] if math.isfinite(reference[3]) else held[3]
        return GuardOutput(held, True)
