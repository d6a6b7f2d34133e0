"""What a plant accepts on its ``control`` topic, and the count of what it refused (pure).

The plant clips a valid control to the actuator limits (:func:`qf_model.saturate_control`),
so a control a little beyond them is a saturated command, not a fault. Refused, dropped
and counted instead (the plant then holds its last valid control, and its failsafe
engages after ``control_timeout`` without one):

* a NaN or infinite entry of Υ = [u − m g [N], τ_ψ, τ_θ, τ_φ [rad/s²]];
* an absurd magnitude, no controller of this quadcopter can mean:
  ``|u − m g| > ABSURD_FACTOR · max_thrust`` [N] or
  ``|τ| > ABSURD_FACTOR · max_angular_acceleration`` [rad/s²];
* a control addressed to another quadcopter: ``header.frame_id`` must be the plant's
  body frame ``quad{i}/base_link`` (numbers are global, so this names the formation too).

This module does not import rclpy.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import ArrayLike

from qf_core.names import body_frame
from qf_model import QuadcopterParameters

ABSURD_FACTOR: Final = 10.0  # times the actuator limit: beyond it a control is refused


@dataclass(frozen=True)
class Refusal:
    """One refused control.

    :param reason: what was wrong, with the value found and the bound.
    :param kind: ``not finite``, ``absurd``, ``wrong agent`` or ``malformed``.
    :param count: refusals of any kind so far, this one included.
    """

    reason: str
    kind: str
    count: int


class ControlGate:
    """Checks each control of one plant and counts the refusals per kind.

    :param agent: the plant's quadcopter (global number).
    :param params: its parameters (the actuator limits).
    """

    def __init__(self, agent: int, params: QuadcopterParameters) -> None:
        self.frame = body_frame(agent)
        assert params.max_thrust is not None  # set by QuadcopterParameters
        self.max_thrust_deviation = ABSURD_FACTOR * float(params.max_thrust)  # [N]
        self.max_torque = ABSURD_FACTOR * params.max_angular_acceleration  # [rad/s²]
        self.counts: Counter[str] = Counter()

    @property
    def total(self) -> int:
        """Refusals of every kind so far."""
        return sum(self.counts.values())

    def check(self, control: ArrayLike, frame_id: str) -> Refusal | None:
        """None when ``control`` is taken, else the refusal (already counted).

        :param control: Υ as received, shape (4,) [N, rad/s², rad/s², rad/s²].
        :param frame_id: the message's ``header.frame_id``.
        """
        kind, reason = self._problem(np.asarray(control, dtype=float), frame_id)
        if kind is None:
            return None
        self.counts[kind] += 1
        return Refusal(reason, kind, self.total)

    def malformed(self, reason: str) -> Refusal:
        """Count bytes on ``control`` that are no ControlInput (a ``CdrError``)."""
        self.counts["malformed"] += 1
        return Refusal(f"malformed bytes: {reason}", "malformed", self.total)

    def _problem(self, u: np.ndarray, frame_id: str) -> tuple[str | None, str]:
        if frame_id != self.frame:
            return "wrong agent", f"addressed to {frame_id!r}, this plant is {self.frame!r}"
        if not np.all(np.isfinite(u)):
            return "not finite", f"control {u.tolist()} is not finite"
        if abs(u[0]) > self.max_thrust_deviation:
            return "absurd", (f"thrust u - m g = {u[0]:g} N is beyond "
                              f"±{self.max_thrust_deviation:g} N")
        if np.max(np.abs(u[1:])) > self.max_torque:
            return "absurd", (f"torques {u[1:].tolist()} rad/s² are beyond "
                              f"±{self.max_torque:g} rad/s²")
        return None, ""
