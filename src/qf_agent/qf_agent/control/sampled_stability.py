"""Stability of the LQR PI law as it is sampled: the control rate its design needs.

Pure numerics: no rclpy here.

The gains of :func:`~.lqr_pi.design_lqr_pi` are continuous-time gains. The agent runs
them every T with the control held in between, so what flies is a sampled-data loop,
and a loop designed for 100 Hz run at 15 Hz may simply be unstable. This module gives
the spectral radius of that loop as a function of T, and the lowest control rate at
which it is still stable with a margin.

The loop (:func:`closed_loop_matrix`).  The law is what :class:`~.lqr_pi.LqrPiController`
runs, its own map S over a hold of T (:meth:`~.lqr_pi.LqrPiController.sampled_law`:
the integrator and the reference model discretised at T), with the command at rest
(u = 0: stability does not depend on the input)::

    Υ_k = F_w w_k + F_x x_k,        w_{k+1} = G_w w_k + G_x x_k,      w = [e_y; x_r]

(F, G: the rows Υ_v and [e_y'; x_r'] of S, the columns [e_y; x_r] and x_q). The plant
is the hover linearisation ``ẋ_q = A_q x_q + B_q Υ`` (eq. 5) under a zero-order hold,
with the control computed at t_k applied from t_k + τ (the delay τ = d T, 0 <= d <= 1,
of the measurement's age, the computation and the transport to the plant)::

    x_{k+1} = Φ(T) x_k + Γ(T − τ) Υ_k + Φ(T − τ) Γ(τ) Υ_{k−1}

    Φ(s) = e^{A_q s},   Γ(s) = ∫₀^s e^{A_q σ} dσ B_q

(:func:`~.reference_model.zero_order_hold`),
so in ``ξ_k = [w_k; x_k; Υ_{k−1}]`` the loop is ``ξ_{k+1} = M(T) ξ_k`` with::

    M(T) = [[G_w,        G_x,              0 ],
            [Γ₀ F_w,     Φ(T) + Γ₀ F_x,    Γ₁],      Γ₀ = Γ(T − τ),  Γ₁ = Φ(T − τ) Γ(τ)
            [F_w,        F_x,              0 ]]

and it is stable when the spectral radius ``ρ(T) = max |eig M(T)| < 1``. For T → 0
without delay ρ(T) → exp(T max Re λ) with λ the closed-loop eigenvalues of the design
(eig(Ã − B̃ K), eq. 16). The analysis is linear: the actuator limits and the
nonlinear plant are left out.

The bound (:func:`stability_bound`).  With the default delay of one whole period
(d = 1: the law uses the odometry of the previous tick and the plant applies the
control at its next one, the worst case of the nodes' loop), ρ(T) is evaluated from
the design period upwards in steps of :data:`SCAN_GROWTH` until it reaches 1, and the
crossing is bisected: that is the longest stable period T₁. The margin is a safety
factor on the rate::

    f_min = SAFETY_FACTOR / T₁   [Hz]

A margin on ρ (ρ <= 1 − ε) is not used: at 100 Hz the design's slowest mode (about
−1.06 1/s) already gives ρ = 0.989, so a fixed ε means a different thing at every T,
and the attitude modes that go unstable first do so abruptly (ρ goes from 0.91 to 1.02
between 10 and 8.3 Hz for the default weights). A factor 2 on the rate leaves room
for the jitter of a loaded machine (single periods up to twice the window's mean) and
for the nonlinear plant at large attitudes. For the default weights and either vehicle
T₁ is about 0.116 s (8.6 Hz), so f_min is about 17 Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import NDArray

from .lqr_pi import LqrPiController
from .reference_model import ControlDesignError, ControllerInputError, zero_order_hold

__all__ = [
    'DEFAULT_DELAY',
    'MAX_PERIOD',
    'SAFETY_FACTOR',
    'SCAN_GROWTH',
    'StabilityBound',
    'closed_loop_matrix',
    'longest_stable_period',
    'spectral_radius',
    'stability_bound',
]

FloatArray = NDArray[np.float64]

DEFAULT_DELAY: Final = 1.0
"""Delay of the control after the measurement it is computed from, in periods (d)."""
SAFETY_FACTOR: Final = 2.0
"""f_min = SAFETY_FACTOR / T₁: the rate margin over the longest stable period (module
docstring)."""
SCAN_GROWTH: Final = 1.25
"""Ratio of two periods the scan for T₁ evaluates (25 % steps, then bisection)."""
MAX_PERIOD: Final = 5.0
"""Longest period [s] the scan looks at: a loop still stable there is reported stable
up to it."""
BISECTION_TOLERANCE: Final = 1e-3
"""Relative width [-] of the bracket of T₁ the bisection stops at."""


def _plant_hold(controller: LqrPiController,
                duration: float) -> tuple[FloatArray, FloatArray]:
    """(Φ(s), Γ(s)) of the plant over ``duration`` = s [s]; (I, 0) for s = 0."""
    a_q, b_q, c_q, d_q = controller.gains.plant
    if duration <= 0.0:
        return np.eye(a_q.shape[0]), np.zeros(b_q.shape)
    hold = zero_order_hold(a_q, b_q, c_q, d_q, duration)
    return hold.phi, hold.gamma


def closed_loop_matrix(controller: LqrPiController, period: float,
                       delay: float = DEFAULT_DELAY) -> FloatArray:
    """M(T) of the module docstring: the sampled loop of ``controller`` at ``period``.

    :param controller: the law (its gains, reference model and feed-forward); its own
        period does not matter, the law is sampled at ``period``.
    :param period: T [s], > 0.
    :param delay: d, the control's delay in periods, 0 <= d <= 1.
    :return: M(T), shape (p + n_r + n_q + m,)² in ξ = [e_y; x_r; x_q; Υ_{k−1}].
    :raises ControllerInputError: on a period that is not finite and > 0, or a delay outside
        [0, 1].
    :raises ControlDesignError: for a plant with feedthrough (D_q ≠ 0), which the law
        adds after its limits and this analysis does not model.
    """
    if not 0.0 <= delay <= 1.0:
        raise ControllerInputError(f'delay: expected 0 <= d <= 1 periods but found {delay!r}')
    if np.any(controller.gains.plant[3]):
        raise ControlDesignError('sampled stability: expected a plant without feedthrough '
                                 '(D_q = 0)')
    law, lay = controller.sampled_law(period), controller.layout
    f_w, f_x = law[lay.control, lay.state], law[lay.control, lay.plant]
    g_w, g_x = law[lay.state_rows, lay.state], law[lay.state_rows, lay.plant]
    tau = delay * period
    holds = {s: _plant_hold(controller, s) for s in {period, period - tau, tau}}  # d = 0, 1: two
    phi_rest, gamma_now = holds[period - tau]
    gamma_late = phi_rest @ holds[tau][1]
    phi = holds[period][0]
    n_w, n_x, m = f_w.shape[1], f_x.shape[1], f_w.shape[0]
    w, x, u = slice(0, n_w), slice(n_w, n_w + n_x), slice(n_w + n_x, n_w + n_x + m)
    loop = np.zeros((u.stop, u.stop))
    loop[w, w], loop[w, x] = g_w, g_x
    loop[x, w], loop[x, x], loop[x, u] = gamma_now @ f_w, phi + gamma_now @ f_x, gamma_late
    loop[u, w], loop[u, x] = f_w, f_x
    return loop


def spectral_radius(controller: LqrPiController, period: float,
                    delay: float = DEFAULT_DELAY) -> float:
    """ρ(T) = max |eig M(T)| of :func:`closed_loop_matrix`; the loop is stable when < 1."""
    eigenvalues = np.linalg.eigvals(closed_loop_matrix(controller, period, delay))
    return float(np.max(np.abs(eigenvalues)))


def longest_stable_period(controller: LqrPiController, start: float,
                          delay: float = DEFAULT_DELAY) -> float:
    """T₁: the period at which ρ first reaches 1, scanning up from ``start`` [s].

    ρ is evaluated at ``start · SCAN_GROWTH^k`` until it is >= 1 (or the period passes
    :data:`MAX_PERIOD`), then the last bracket is bisected to a relative width of
    :data:`BISECTION_TOLERANCE`; the stable end of the bracket is returned.

    :return: T₁ [s]; :data:`MAX_PERIOD` when the loop is stable up to there.
    :raises ControlDesignError: when the loop is not stable at ``start`` already.
    """
    radius = spectral_radius(controller, start, delay)
    if not radius < 1.0:
        raise ControlDesignError(
            f'the sampled loop is unstable at its own period {start:g} s '
            f'({1.0 / start:g} Hz): spectral radius {radius:.4f} >= 1 with a delay of '
            f'{delay:g} period(s)')
    stable = start
    while stable < MAX_PERIOD:
        trial = min(stable * SCAN_GROWTH, MAX_PERIOD)
        if spectral_radius(controller, trial, delay) >= 1.0:
            unstable = trial
            break
        stable = trial
    else:
        return MAX_PERIOD
    while unstable - stable > BISECTION_TOLERANCE * stable:
        middle = 0.5 * (stable + unstable)
        if spectral_radius(controller, middle, delay) < 1.0:
            stable = middle
        else:
            unstable = middle
    return stable


@dataclass(frozen=True)
class StabilityBound:
    """The control rates a design is stable at, sampled (:func:`stability_bound`).

    :param design_period: T the law was built for [s].
    :param design_radius: ρ at the design period [-].
    :param longest_stable_period: T₁ [s], where ρ reaches 1.
    :param delay: d, the delay assumed [periods].
    :param safety_factor: the factor on the rate over 1 / T₁ [-].
    """

    design_period: float
    design_radius: float
    longest_stable_period: float
    delay: float = DEFAULT_DELAY
    safety_factor: float = SAFETY_FACTOR

    @property
    def min_stable_rate(self) -> float:
        """f_min = safety_factor / T₁ [Hz]: below it the loop is not safely stable."""
        return self.safety_factor / self.longest_stable_period

    @property
    def design_rate(self) -> float:
        """1 / design_period [Hz]."""
        return 1.0 / self.design_period

    @property
    def design_holds(self) -> bool:
        """Whether the design rate is at least the minimum stable rate."""
        return self.design_rate >= self.min_stable_rate

    def summary(self) -> str:
        """One line: ρ at the design rate, where ρ reaches 1, the minimum stable rate."""
        line = (f'sampled loop: spectral radius {self.design_radius:.4f} at '
                f'{self.design_rate:g} Hz, 1 at {1.0 / self.longest_stable_period:.1f} Hz '
                f'(T {self.longest_stable_period:.3f} s, {self.delay:g} period(s) of '
                f'delay); minimum stable rate {self.min_stable_rate:.1f} Hz '
                f'(x{self.safety_factor:g})')
        if not self.design_holds:
            line += ' ABOVE the design rate: expect overrun'
        return line


def stability_bound(controller: LqrPiController, delay: float = DEFAULT_DELAY,
                    safety_factor: float = SAFETY_FACTOR) -> StabilityBound:
    """The stability bound of ``controller`` from its own period up (module docstring).

    :param controller: the law as the agent runs it; its period is the design period.
    :param delay: d [periods], 0 <= d <= 1.
    :param safety_factor: the margin on the rate, >= 1.
    :raises ControlDesignError: when the loop is unstable at the design period.
    :raises ControllerInputError: on a delay outside [0, 1] or a safety factor below 1.
    """
    if not (math.isfinite(safety_factor) and safety_factor >= 1.0):
        raise ControllerInputError(
            f'safety_factor: expected a finite number >= 1 but found {safety_factor!r}')
    period = controller.period
    return StabilityBound(period, spectral_radius(controller, period, delay),
                          longest_stable_period(controller, period, delay), delay,
                          safety_factor)
