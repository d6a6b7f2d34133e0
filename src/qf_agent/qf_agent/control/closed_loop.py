"""Closed-loop frequency response of the LQR PI law on its design model (python-control).

Pure numerics: no rclpy here.

The law of :class:`~.lqr_pi.LqrPiController` on the linear plant of eq. (5), in
continuous time (the 100 Hz hold is left out), with the reference generator
(:class:`~.reference_model.ReferenceGenerator`) driven by ``u = [r; ṙ; r̈]`` and
``Y = C_g x_r + D_g u``.  With the control written as
``Υ = F_e e_y + F_x x_q + F_r x_r + F_u u``:

* paper's law: ``F_e = −K_I``, ``F_x = −K_xq``, ``F_r = −K_xr``, ``F_u = 0``;
* feed-forward: ``L = M_u + K_xq M_x``, ``F_e = −K_I``, ``F_x = −K_xq``,
  ``F_r = L C_g``, ``F_u = L D_g``;

the closed loop in ``X = [e_y; x_q; x_r]`` is::

    ė_y = (C_q + D_q F_x) x_q + D_q F_e e_y + (D_q F_r − C_g,1) x_r + (D_q F_u − D_g,1) u
    ẋ_q = A_q x_q + B_q Υ,     ẋ_r = A_r x_r + B_g u,     y_q = C_q x_q + D_q Υ

(C_g,1, D_g,1: the y_r rows).  For a sinusoidal command r = r̂ e^{jωt} the input is
``u = [I; jω I; −ω² I] r̂``, so the response from r to y_q is::

    H(jω) = G(jω) [I; jω I; −ω² I]

with G the state-space system above (:class:`control.StateSpace`).  |H_ii| is the
amplitude ratio of output i and −arg H_ii its phase lag.
"""

from __future__ import annotations

import control  # type: ignore[import-untyped]
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .lqr_pi import LqrPiGains

FloatArray = NDArray[np.float64]


def closed_loop_system(gains: LqrPiGains,
                       feedforward: tuple[ArrayLike, ArrayLike] | None) -> control.StateSpace:
    """G of the module docstring: input ``u = [r; ṙ; r̈]`` (3p), output y_q (p).

    :param gains: the design (:func:`~.lqr_pi.design_lqr_pi`).
    :param feedforward: (M_x, M_u) of the reference-state feed-forward, None: the paper's law.
    """
    a_q, b_q, c_q, d_q = gains.plant
    p, n_q = c_q.shape[0], a_q.shape[0]
    generator = gains.reference_model.generator(feedforward is not None)
    n_r = generator.A.shape[0]
    f_e, f_x = -gains.K_I, -gains.K_xq
    if feedforward is None:
        f_r, f_u = -gains.K_xr, np.zeros((b_q.shape[1], 3 * p))
    else:
        m_x, m_u = (np.asarray(m, dtype=float) for m in feedforward)
        lift = m_u + gains.K_xq @ m_x
        f_r, f_u = lift @ generator.C, lift @ generator.D
    c_g1, d_g1 = generator.C[:p], generator.D[:p]
    size = p + n_q + n_r
    a = np.zeros((size, size))
    b = np.zeros((size, 3 * p))
    e, x, r = slice(0, p), slice(p, p + n_q), slice(p + n_q, size)
    a[e, e], a[e, x], a[e, r] = d_q @ f_e, c_q + d_q @ f_x, d_q @ f_r - c_g1
    a[x, e], a[x, x], a[x, r] = b_q @ f_e, a_q + b_q @ f_x, b_q @ f_r
    a[r, r] = generator.A
    b[e], b[x], b[r] = d_q @ f_u - d_g1, b_q @ f_u, generator.B
    c = np.hstack([d_q @ f_e, c_q + d_q @ f_x, d_q @ f_r])
    return control.ss(a, b, c, d_q @ f_u)


def frequency_response(gains: LqrPiGains, feedforward: tuple[ArrayLike, ArrayLike] | None,
                       omega: float) -> NDArray[np.complex128]:
    """H(jω) from the command r to y_q, shape (p, p) (module docstring).

    :param omega: ω [rad/s], >= 0.
    """
    system = closed_loop_system(gains, feedforward)
    p = system.noutputs
    g = np.asarray(system(1j * omega), dtype=complex).reshape(p, 3 * p)
    s = 1j * omega
    return np.asarray(g[:, :p] + s * g[:, p:2 * p] + s * s * g[:, 2 * p:], dtype=complex)


def amplitude_and_lag(gains: LqrPiGains, feedforward: tuple[ArrayLike, ArrayLike] | None,
                      omega: float, output: int) -> tuple[float, float]:
    """(|H_ii(jω)|, −arg H_ii(jω) [rad]) of tracked output ``output`` (0: x, 1: y, 2: z)."""
    h = frequency_response(gains, feedforward, omega)[output, output]
    return float(abs(h)), float(-np.angle(h))
