"""What the controller is asked to track in each flight mode (pure, no rclpy).

The commanded slot of agent i is the virtual leader plus its formation offset,
r = p_VL + Δ_i (paper, Section 4.2), with the virtual leader's yaw. When no
command source is fresh the agent holds the last commanded slot (hover); after
the land timeout it descends from where it is at ``landing_rate`` and, once on
the ground, switches the motors off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qf_common.vocabulary import AgentMode

from .failover.source_selection import Command

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class GuidanceOutput:
    """r = [x, y, z, ψ] to track [m; world, rad], or None with motors off."""

    reference: FloatArray | None
    mode: str
    commanded_slot: FloatArray | None


class SlotGuidance:
    """Turns the selected command and mode into the tracked reference.

    :param formation_offset: Δ_i, the agent's separation from the virtual leader [m; world].
    :param ground_height: height of the ground [m; world z].
    :param landing_rate: descent speed of the reference while landing [m/s].
    :param landed_height: height above ground under which a landing is complete [m].
    """

    def __init__(
        self,
        formation_offset: ArrayLike,
        ground_height: float = 0.0,
        landing_rate: float = 0.5,
        landed_height: float = 0.05,
    ) -> None:
        offset = np.asarray(formation_offset, dtype=float)
        if offset.shape != (3,) or not np.all(np.isfinite(offset)):
            raise ValueError(f"formation_offset: expected 3 finite numbers [m], found {formation_offset!r}")
        if landing_rate <= 0:
            raise ValueError(f"landing_rate: expected > 0 m/s, found {landing_rate}")
        self.formation_offset = offset
        self.ground_height = ground_height
        self.landing_rate = landing_rate
        self.landed_height = landed_height
        self._held: FloatArray | None = None
        self._landing: FloatArray | None = None

    def slot(self, command: Command) -> FloatArray:
        """r = [p_VL + Δ_i, ψ_VL]."""
        return np.array([*(np.asarray(command.position) + self.formation_offset), command.yaw])

    def update(self, mode: str, command: Command | None, position: FloatArray, dt: float) -> GuidanceOutput:
        """Reference for this control period.

        :param mode: source-selection mode (waiting, tracking, holding, landing).
        :param command: the command in use (the last one while holding or landing).
        :param position: measured position [m; world].
        :param dt: time since the last call [s].
        """
        if mode == AgentMode.WAITING or command is None:
            return GuidanceOutput(None, AgentMode.WAITING, None)
        slot = self.slot(command)
        if mode == AgentMode.TRACKING:
            self._held = slot
            self._landing = None
            return GuidanceOutput(slot, AgentMode.TRACKING, slot)
        held = self._held if self._held is not None else slot
        if mode == AgentMode.HOLDING:
            return GuidanceOutput(held, AgentMode.HOLDING, slot)
        if mode == AgentMode.LANDING:
            if self._landing is None:
                self._landing = np.array([position[0], position[1], position[2], held[3]])
            self._landing[2] = max(self.ground_height, self._landing[2] - self.landing_rate * dt)
            if position[2] - self.ground_height <= self.landed_height:
                return GuidanceOutput(None, AgentMode.LANDED, slot)
            return GuidanceOutput(self._landing.copy(), AgentMode.LANDING, slot)
        raise ValueError(f"unknown mode {mode!r}")
