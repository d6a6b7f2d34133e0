"""Bumpless (re)starts of the LQR PI law as flight modes come and go (pure, no rclpy).

The law runs only while guidance gives a reference r to track. Each time it
starts (the first reference, or again after waiting, landing or a refused
period) it is reset from the measured state (:meth:`LqrPiController.reset`: x_r at
the steady state of the current output, e_y such that Υ = 0 there), so the first
period after a (re)start gives the bumpless Υ = 0 whatever r is, and the
integrators start from there. Without a reference the law stops: nothing is sent
while waiting (the plant stays in its failsafe on the ground); once landed the
motors-off input Υ = [−m g, 0, 0, 0] is sent (zero thrust).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qf_core.vocabulary import AgentMode

from .lqr_pi import LqrPiController

FloatArray = NDArray[np.float64]


class RestartingController:
    """Runs an :class:`LqrPiController` while there is a reference, restarting it bumplessly.

    :param controller: the designed law; its period is the control period.
    :param motors_off: Υ that switches the motors off [N, rad/s², rad/s², rad/s²],
        ``[−m g, 0, 0, 0]`` for the quadcopter of mass m.
    """

    def __init__(self, controller: LqrPiController, motors_off: ArrayLike) -> None:
        self.controller = controller
        self._motors_off = np.asarray(motors_off, dtype=float)
        self._running = False

    @property
    def running(self) -> bool:
        """True while the law runs (since its last bumpless reset)."""
        return self._running

    @property
    def reference_output(self) -> FloatArray | None:
        """y_r [m, m, m, rad] the law tracks now; None while it is stopped."""
        return self.controller.reference_output if self._running else None

    def stop(self) -> None:
        """Stop the law: the next period with a reference restarts it bumplessly (used when
        the measurements stopped and resumed: a plant restarted, a link back)."""
        self._running = False

    def step(self, x_q: ArrayLike, reference: ArrayLike | None, mode: str,
             periods: int = 1, rates: ArrayLike | None = None) -> FloatArray | None:
        """Υ for this period, or None when nothing is to be sent.

        :param x_q: measured plant state [m, m/s, rad, rad/s; world ENU].
        :param reference: r = [x, y, z, ψ] to track [m; world, rad], None to stop.
        :param mode: the flight mode of this period (``landed`` sends motors off).
        :param periods: whole control periods since the previous step, >= 1 (more
            than 1 after a late period: :meth:`LqrPiController.update`).
        :param rates: [ṙ; r̈] of the reference, shape (2, 4), for a feed-forward law;
            None: at rest.
        :return: Υ to hold over the period; the motors-off Υ when landed; None
            otherwise without a reference.
        :raises ValueError: when the law refuses the state or the reference
            (:class:`ControllerInputError`) or cannot restart; the law is then
            stopped and restarts bumplessly at the next period.
        """
        if reference is None:
            self._running = False
            return self._motors_off.copy() if mode == AgentMode.LANDED else None
        try:
            if not self._running:
                self.controller.reset(x_q, reference)
                self._running = True
            return self.controller.update(x_q, reference, periods, rates)
        except ValueError:
            self._running = False
            raise
