"""What the controller is asked to track in each flight mode (pure, no rclpy).

The commanded slot of agent i is the virtual leader plus its formation offset,
with the virtual leader's yaw (paper, Section 4.2):

.. math:: r = [p_{VL} + \\Delta_i, \\psi_{VL}].

The offset :math:`\\Delta_i` is in the world frame and does not rotate with the yaw.
With command feed-forward (``feedforward``) the slot moves with the virtual leader
between commands: a command of age :math:`a` (now minus its stamp) gives

.. math:: r = [p_{VL} + v_{VL} a + \\tfrac{1}{2} a_{VL} a^2 + \\Delta_i, \\psi_{VL}],
   \\quad \\dot r = [v_{VL} + a_{VL} a, 0], \\quad \\ddot r = [a_{VL}, 0]

(:attr:`GuidanceOutput.rates`, for the law's reference-state feed-forward); the held
slot (no fresh source) and the landing reference have no rates.
When no command source is fresh the agent holds the last commanded slot (hover);
after the land timeout it descends from where it is at ``landing_rate``, down to
the ground height, and once within ``landed_height`` of the ground it switches the
motors off. The modes are those of :class:`qf_core.vocabulary.AgentMode`, as
:class:`~qf_agent.failover.source_selection.SourceSelector` returns them.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qf_core.checks import finite_vector, positive_number
from qf_core.vocabulary import AgentMode, Phase

from .failover.source_selection import Command

FloatArray = NDArray[np.float64]


class GuidanceOutput(NamedTuple):
    """What to track this control period (a named tuple: built every period, cheaply).

    :param reference: r = [x, y, z, psi] to track [m; world frame, rad about world z],
        shape (4,); None with the motors off (waiting, landed).
    :param mode: ``waiting``, ``tracking``, ``holding``, ``landing`` or ``landed``.
    :param commanded_slot: the slot of the command in use, [p_VL + Delta_i, psi_VL]
        [m; world frame, rad], shape (4,); None while waiting.
    :param rates: [ṙ; r̈] of the reference [m/s, rad/s; m/s², rad/s²], shape (2, 4),
        while tracking with feed-forward; None otherwise (the reference is at rest).
    """

    reference: FloatArray | None
    mode: AgentMode
    commanded_slot: FloatArray | None
    rates: FloatArray | None = None


class SlotGuidance:
    """Turns the selected command and mode into the tracked reference.

    :param formation_offset: Delta_i, the agent's separation from the virtual leader
        [m; world frame], shape (3,).
    :param ground_height: height of the ground [m; world z].
    :param landing_rate: descent speed of the reference while landing [m/s], > 0.
    :param landed_height: height above ground under which a landing is complete [m].
    :param feedforward: move the slot with the command's velocity and acceleration and
        give its rates (module docstring); False: the paper's held command.
    :param max_extrapolation: longest command age the slot is moved over [s].
    :raises ValueError: when ``formation_offset`` is not three finite numbers or
        ``landing_rate`` is not a finite number > 0.
    """

    def __init__(
        self,
        formation_offset: ArrayLike,
        ground_height: float = 0.0,
        landing_rate: float = 0.5,
        landed_height: float = 0.05,
        feedforward: bool = False,
        max_extrapolation: float = 1.0,
    ) -> None:
        self.formation_offset = finite_vector(formation_offset, 3, "formation_offset")
        dx, dy, dz = self.formation_offset.tolist()
        self._offset = (dx, dy, dz)  # Δ_i as floats, for slot
        self.ground_height = ground_height
        self.landing_rate = positive_number(landing_rate, "landing_rate")
        self.landed_height = landed_height
        self.feedforward = feedforward
        self.max_extrapolation = positive_number(max_extrapolation, "max_extrapolation")
        self._held: FloatArray | None = None
        self._landing: FloatArray | None = None

    def slot(self, command: Command, age: float = 0.0) -> FloatArray:
        """The commanded slot r = [p_VL + Delta_i, psi_VL], moved over ``age`` with
        feed-forward (module docstring).

        Delta_i is the command's offset for this agent when it carries one (a
        reshaped formation, a joined quadcopter), else ``formation_offset``.

        :param command: the virtual-leader command.
        :param age: now minus the command's stamp [s]; clipped to [0, max_extrapolation].
        :return: [x, y, z, psi] [m; world frame, rad], shape (4,).
        """
        dx, dy, dz = self._offset if command.offset is None else command.offset
        px, py, pz = command.position
        x, y, z = px + dx, py + dy, pz + dz
        if self.feedforward:  # p + v a + a_VL a² / 2, entry by entry
            a = self._age(age)
            (vx, vy, vz), (ax, ay, az) = command.velocity, command.acceleration
            x = x + vx * a + 0.5 * ax * a * a
            y = y + vy * a + 0.5 * ay * a * a
            z = z + vz * a + 0.5 * az * a * a
        return np.array([x, y, z, command.yaw])

    def rates(self, command: Command, age: float = 0.0) -> FloatArray | None:
        """[ṙ; r̈] of the slot, shape (2, 4), with feed-forward; None without."""
        if not self.feedforward:
            return None
        a = self._age(age)
        (vx, vy, vz), (ax, ay, az) = command.velocity, command.acceleration
        return np.array([[vx + ax * a, vy + ay * a, vz + az * a, 0.0], [ax, ay, az, 0.0]])

    def _age(self, age: float) -> float:
        return min(max(float(age), 0.0), self.max_extrapolation) if math.isfinite(age) else 0.0

    def hold_here(self, position: FloatArray, yaw: float) -> None:
        """Hold ``position`` [m; world frame] at ``yaw`` [rad] from now on, instead of the
        last slot tracked: where the vehicle is when it must stop (an overrun,
        :mod:`qf_agent.rate_guard`), until it tracks a slot again or lands."""
        self._held = np.array([position[0], position[1], position[2], yaw], dtype=float)

    def update(self, mode: str, command: Command | None, position: FloatArray,
               dt: float, age: float = 0.0) -> GuidanceOutput:
        """Reference for this control period.

        * ``waiting`` (or no command yet): no reference, motors off.
        * ``tracking``: the slot of ``command``; it becomes the slot to hold.
        * ``holding``: the last slot tracked (the slot of ``command`` when none was).
        * a command that releases the agent (:attr:`Command.released`) lands it, as
          ``landing`` does, with no commanded slot (it is no longer in the formation);
          so does a command of phase ``land`` (the station lands the formation), the
          slot kept.
        * ``landing``: from the position where the landing began, at the held yaw,
          the reference height descends ``z <- max(ground_height, z - landing_rate *
          dt)`` each period; once ``position_z - ground_height <= landed_height`` the
          mode is ``landed`` with no reference (motors off).

        :param mode: source-selection mode (waiting, tracking, holding, landing).
        :param command: the command in use (the last one while holding or landing).
        :param position: measured position [m; world frame], shape (3,).
        :param dt: time since the last call [s].
        :param age: now minus the stamp of ``command`` [s] (feed-forward only).
        :return: the reference, the mode flown, the commanded slot and its rates.
        :raises ValueError: for a mode other than the four above.
        """
        if mode == AgentMode.WAITING or command is None:
            return GuidanceOutput(None, AgentMode.WAITING, None)
        slot = self.slot(command, age)
        if ((command.released or command.phase == Phase.LAND)
                and mode in (AgentMode.TRACKING, AgentMode.HOLDING)):
            mode = AgentMode.LANDING  # released, or the formation lands: land where it is
        if mode == AgentMode.TRACKING:
            self._held = slot
            self._landing = None
            return GuidanceOutput(slot, AgentMode.TRACKING, slot, self.rates(command, age))
        slot = self.slot(command)  # not tracking: the last command as sent, not moved on
        held = self._held if self._held is not None else slot
        if mode == AgentMode.HOLDING:
            return GuidanceOutput(held, AgentMode.HOLDING, slot)
        if mode == AgentMode.LANDING:
            if self._landing is None:
                self._landing = np.array([position[0], position[1], position[2], held[3]])
            self._landing[2] = max(self.ground_height,
                                   self._landing[2] - self.landing_rate * dt)
            own = None if command.released else slot  # released: no slot in the formation
            if position[2] - self.ground_height <= self.landed_height:
                return GuidanceOutput(None, AgentMode.LANDED, own)
            return GuidanceOutput(self._landing.copy(), AgentMode.LANDING, own)
        raise ValueError(f"unknown mode {str(mode)!r}")
