"""The nearest other quadcopter an agent has heard from (pure, no rclpy).

Agents report their position in their status; an agent watches some of them and
reports the nearest, ``AgentStatus.nearest_neighbour`` and its distance
``||p_own − p_j||_2`` [m] (the metric of eq. 1). A report counts while it is at
most ``timeout`` old.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qf_core.checks import positive_number

FloatArray = NDArray[np.float64]

NO_NEIGHBOUR = 0
"""``nearest_neighbour`` when no fresh report is known (agents are numbered from 1)."""


class NearestNeighbour:
    """Latest reported positions of the watched agents, and the nearest of them.

    :param own: this agent's number; its own reports are ignored.
    :param timeout: a report older than this no longer counts [s], > 0.
    :raises ValueError: when ``timeout`` is not a finite number > 0.
    """

    def __init__(self, own: int, timeout: float) -> None:
        self.own = own
        self.timeout = positive_number(timeout, "neighbour timeout")
        self._heard: dict[int, tuple[float, FloatArray]] = {}

    def heard(self, agent: int, position: ArrayLike, now: float) -> None:
        """Take a position report.

        :param agent: the reporting agent's number.
        :param position: its position [m; world].
        :param now: arrival time [s; node clock].
        """
        if agent != self.own:
            self._heard[int(agent)] = (now, np.asarray(position, dtype=float))

    def nearest(self, position: ArrayLike, now: float) -> tuple[int, float]:
        """(agent, distance [m]) of the nearest fresh report; (0, NaN) when there is none.

        On equal distances the agent heard from first wins.

        :param position: own position [m; world].
        :param now: current time [s; node clock].
        """
        own = np.asarray(position, dtype=float)
        nearest, distance = NO_NEIGHBOUR, math.nan
        for agent, (heard, other) in self._heard.items():
            if now - heard <= self.timeout:
                dist = float(np.linalg.norm(other - own))
                if not dist >= distance:  # also true while distance is NaN
                    nearest, distance = agent, dist
        return nearest, distance

    def position_of(self, agent: int, now: float) -> FloatArray | None:
        """Last reported position of ``agent`` [m; world] while fresh, else None."""
        heard = self._heard.get(int(agent))
        if heard is None or now - heard[0] > self.timeout:
            return None
        return heard[1].copy()
