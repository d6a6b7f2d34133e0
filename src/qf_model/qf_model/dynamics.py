"""The paper's quadcopter model: nonlinear eq. (2), actuator limits, hover linearisation.

State x_q, control Υ, units and frames as in :mod:`qf_model.state`:
x_q = [x, ẋ, y, ẏ, z, ż, ψ, ψ̇, θ, θ̇, φ, φ̇] [m, m/s, rad, rad/s; world ENU] and
Υ = [u − m g [N], τ_ψ, τ_θ, τ_φ [rad/s²]] (eq. 3).

Pure numerics: no rclpy here.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from qf_core.checks import FloatArray

from .parameters import QuadcopterParameters
from .state import (
    N_CONTROLS,
    N_STATES,
    PHI,
    PHI_DOT,
    PSI,
    PSI_DOT,
    TAU_PHI,
    TAU_PSI,
    TAU_THETA,
    THETA,
    THETA_DOT,
    THRUST,
    TRACKED_OUTPUT_INDICES,
    X_DOT,
    Y_DOT,
    Z_DOT,
    X,
    Y,
    Z,
    tracked_output_matrix,
)


class StateSpaceMatrices(NamedTuple):
    """Continuous-time LTI model ``ẋ = A x + B Υ``, ``y = C x + D Υ`` (eq. 5)."""

    A: FloatArray  #: (n, n) state matrix
    B: FloatArray  #: (n, m) input matrix
    C: FloatArray  #: (p, n) output matrix
    D: FloatArray  #: (p, m) feedthrough matrix


#: Limited actuation (u [N], τ_ψ, τ_θ, τ_φ [rad/s²]): total thrust, not its deviation.
Actuation = tuple[float, float, float, float]
#: Translational accelerations (ẍ, ÿ, z̈) [m/s²; world ENU] at the tilt (θ, φ) [rad], for one
#: actuation held: the only part of ẋ_q that differs between eq. (2) and its linearisation.
Accelerations = Callable[[float, float], tuple[float, float, float]]
#: A model's :data:`Accelerations` for an actuation (:func:`nonlinear_accelerations`,
#: :func:`linear_accelerations`).
AccelerationModel = Callable[[Actuation, QuadcopterParameters], Accelerations]


def limited_actuation(control: Sequence[float] | FloatArray,
                      params: QuadcopterParameters) -> Actuation:
    """Total thrust and torques that the actuators deliver for the command Υ.

    ::

        u   = min(max(m g + Υ₁, 0), max_thrust)                      [N]
        τ_i = min(max(Υ_i, −max_angular_acceleration), +max_angular_acceleration)

    :param control: Υ = [u − m g [N], τ_ψ, τ_θ, τ_φ [rad/s²]].
    :param params: the quadcopter's parameters.
    :return: (u [N], τ_ψ, τ_θ, τ_φ [rad/s²]), plain floats.
    """
    limit = params.max_angular_acceleration
    return (
        min(max(params.hover_thrust + float(control[THRUST]), 0.0), params.thrust_limit),
        min(max(float(control[TAU_PSI]), -limit), limit),
        min(max(float(control[TAU_THETA]), -limit), limit),
        min(max(float(control[TAU_PHI]), -limit), limit),
    )


def control_bounds(params: QuadcopterParameters) -> tuple[FloatArray, FloatArray]:
    """Lower and upper bounds of Υ that the actuators deliver (:func:`limited_actuation`).

    ::

        −m g ≤ Υ₁ ≤ max_thrust − m g                        [N]
        −max_angular_acceleration ≤ τ_ψ, τ_θ, τ_φ ≤ +max_angular_acceleration   [rad/s²]

    :param params: the quadcopter's parameters.

    :return: (lower, upper) of Υ = [u − m g [N], τ_ψ, τ_θ, τ_φ [rad/s²]]; ``np.clip(Υ, lower,
        upper)`` equals :func:`saturate_control`.
    """
    limit = params.max_angular_acceleration
    lower = np.array([-params.hover_thrust, -limit, -limit, -limit])
    upper = np.array([params.thrust_limit - params.hover_thrust, limit, limit, limit])
    return lower, upper


def saturate_control(control: FloatArray, params: QuadcopterParameters) -> FloatArray:
    """Apply the actuator limits to Υ.

    The total thrust ``u = m g + Υ₁`` is clipped to ``[0, max_thrust]`` and each
    torque τ to ``[−max_angular_acceleration, +max_angular_acceleration]``
    (:func:`limited_actuation`).

    :param control: Υ = [u − m g [N], τ_ψ, τ_θ, τ_φ [rad/s²]].
    :param params: the quadcopter's parameters.
    :return: The control actually applied, in the same units.
    """
    thrust, tau_psi, tau_theta, tau_phi = limited_actuation(control, params)
    return np.array([thrust - params.hover_thrust, tau_psi, tau_theta, tau_phi])


def nonlinear_accelerations(actuation: Actuation, params: QuadcopterParameters) -> Accelerations:
    """The translational part of eq. (2) for the limited actuation, held::

        ẍ = −u sin θ / m,   ÿ = u cos θ sin φ / m,   z̈ = u cos θ cos φ / m − g   [m/s²]

    :param actuation: from :func:`limited_actuation` (u [N] and the torques).
    :param params: the quadcopter's parameters (m [kg], g [m/s²]).
    :return: (θ, φ) [rad] -> (ẍ, ÿ, z̈) [m/s²; world ENU], in plain floats.
    """
    thrust = actuation[THRUST]
    negative = -thrust
    m, g = params.mass, params.gravity
    sin, cos = math.sin, math.cos

    def accelerations(theta: float, phi: float) -> tuple[float, float, float]:
        thrust_cos_theta = thrust * cos(theta)
        return (negative * sin(theta) / m, thrust_cos_theta * sin(phi) / m,
                thrust_cos_theta * cos(phi) / m - g)
    return accelerations


def nonlinear_rates(state: Sequence[float], actuation: Actuation,
                    params: QuadcopterParameters) -> list[float]:
    """Eq. (2) in plain floats: ẋ_q for the limited actuation.

    Python floats are cheaper than numpy arrays of twelve entries, and give the same
    numbers.  The translational accelerations are :func:`nonlinear_accelerations`, the
    rest is kinematic; equations and units as in :func:`nonlinear_derivative`;
    ``actuation`` comes from :func:`limited_actuation`.
    """
    _, tau_psi, tau_theta, tau_phi = actuation
    ax, ay, az = nonlinear_accelerations(actuation, params)(state[THETA], state[PHI])
    return [state[X_DOT], ax, state[Y_DOT], ay, state[Z_DOT], az,
            state[PSI_DOT], tau_psi, state[THETA_DOT], tau_theta, state[PHI_DOT], tau_phi]


def nonlinear_derivative(state: FloatArray, control: FloatArray,
                         params: QuadcopterParameters) -> FloatArray:
    """State derivative of the nonlinear model, eq. (2), with actuator limits.

    With ``u = m g + Υ₁`` clipped to ``[0, max_thrust]`` [N] and each torque
    clipped to ``±max_angular_acceleration`` [rad/s²] (actuator limits, not in
    the paper)::

        m ẍ = −u sin θ
        m ÿ =  u cos θ sin φ
        m z̈ =  u cos θ cos φ − m g
        ψ̈ = τ_ψ,   θ̈ = τ_θ,   φ̈ = τ_φ

    (the paper prints ``m ẋ`` in the first line; it is an acceleration like the
    other two).  Yaw does not enter the translational equations in this model.
    The simulator integrates the same equations in plain floats
    (:func:`nonlinear_accelerations`, :func:`nonlinear_rates`).

    :param state: x_q = [x, ẋ, y, ẏ, z, ż, ψ, ψ̇, θ, θ̇, φ, φ̇] [m, m/s, rad, rad/s; world ENU].
    :param control: Υ = [u − m g [N], τ_ψ, τ_θ, τ_φ [rad/s²]].
    :param params: the quadcopter's parameters.
    :return: ẋ_q in the same order [m/s, m/s², rad/s, rad/s²].
    """
    rates = nonlinear_rates(np.asarray(state, dtype=float).tolist(),
                            limited_actuation(control, params), params)
    return np.array(rates, dtype=float)


@lru_cache(maxsize=32)
def _linear_model_cached(params: QuadcopterParameters) -> StateSpaceMatrices:
    g = params.gravity
    a = np.zeros((N_STATES, N_STATES))
    for position, rate in ((X, X_DOT), (Y, Y_DOT), (Z, Z_DOT),
                           (PSI, PSI_DOT), (THETA, THETA_DOT), (PHI, PHI_DOT)):
        a[position, rate] = 1.0
    a[X_DOT, THETA] = -g       # ẍ = −g θ
    a[Y_DOT, PHI] = g          # ÿ =  g φ
    b = np.zeros((N_STATES, N_CONTROLS))
    b[Z_DOT, THRUST] = 1.0 / params.mass   # z̈ = Υ₁ / m
    b[PSI_DOT, TAU_PSI] = 1.0              # ψ̈ = τ_ψ
    b[THETA_DOT, TAU_THETA] = 1.0          # θ̈ = τ_θ
    b[PHI_DOT, TAU_PHI] = 1.0              # φ̈ = τ_φ
    c = tracked_output_matrix()
    d = np.zeros((c.shape[0], N_CONTROLS))
    for matrix in (a, b, c, d):
        matrix.flags.writeable = False
    return StateSpaceMatrices(a, b, c, d)


def linear_model(params: QuadcopterParameters) -> StateSpaceMatrices:
    """Hover linearisation (A_q, B_q, C_q, D_q) of eq. (2), the plant of eq. (5).

    Linearised about hover (θ = φ = 0, u = m g, any position and yaw)::

        ẍ = −g θ,   ÿ = g φ,   z̈ = Υ₁ / m,   ψ̈ = τ_ψ,   θ̈ = τ_θ,   φ̈ = τ_φ

    so A_q (12×12) is three translational and three angular double integrators
    coupled by ``∓g``, and B_q (12×4) feeds Υ into ż, ψ̇, θ̇, φ̇.

    C_q (4×12) selects the tracked performance outputs ``y_q = [x, y, z, ψ]``
    [m, m, m, rad] and D_q = 0 (4×4).  The paper's performance output is
    [x y z], but it reports the servomechanism rank test of eq. (20),
    ``rank [[A_q, B_q], [C_q, D_q]] = n_q + m_q = 16``; with three outputs that
    matrix is 15×16 and its rank cannot exceed 15.  Four tracked outputs are
    needed, and yaw, which is decoupled from translation, is the fourth.  The
    paper's six-output vector is :func:`measured_output_matrix`.

    :param params: the quadcopter's parameters.
    :return: Read-only matrices (A_q, B_q, C_q, D_q).
    """
    return _linear_model_cached(params)


def linear_accelerations(actuation: Actuation, params: QuadcopterParameters) -> Accelerations:
    """The translational part of the hover linearisation (:func:`linear_model`)::

        ẍ = −g θ,   ÿ = g φ,   z̈ = (1/m) (u − m g)   [m/s²]

    the same floating-point operations as the rows of ``A_q x_q + B_q sat(Υ)`` without
    their zero terms, so the same numbers.

    :param actuation: from :func:`limited_actuation` (u [N] and the torques).
    :param params: the quadcopter's parameters (m [kg], g [m/s²]).
    :return: (θ, φ) [rad] -> (ẍ, ÿ, z̈) [m/s²; world ENU], in plain floats.
    """
    g = params.gravity
    negative_g = -g
    vertical = (1.0 / params.mass) * (actuation[THRUST] - params.hover_thrust)

    def accelerations(theta: float, phi: float) -> tuple[float, float, float]:
        return negative_g * theta, g * phi, vertical
    return accelerations


def linear_rates(state: Sequence[float], actuation: Actuation,
                 params: QuadcopterParameters) -> list[float]:
    """``A_q x_q + B_q sat(Υ)`` of :func:`linear_model` in plain floats.

    Row by row, with ``sat(Υ)₁ = u − m g``::

        ẍ = −g θ,   ÿ = g φ,   z̈ = (1/m) (u − m g),   ψ̈ = τ_ψ,   θ̈ = τ_θ,   φ̈ = τ_φ

    (:func:`linear_accelerations` and the kinematic rows).  The same actuator limits as
    eq. (2) apply, so the two models differ only in the rigid-body equations.  Units
    and order as in :func:`nonlinear_derivative`, ``actuation`` from
    :func:`limited_actuation`.
    """
    _, tau_psi, tau_theta, tau_phi = actuation
    ax, ay, az = linear_accelerations(actuation, params)(state[THETA], state[PHI])
    return [state[X_DOT], ax, state[Y_DOT], ay, state[Z_DOT], az,
            state[PSI_DOT], tau_psi, state[THETA_DOT], tau_theta, state[PHI_DOT], tau_phi]


def reference_state_matrices(params: QuadcopterParameters) -> tuple[FloatArray, FloatArray]:
    """Reference state and input of the hover linearisation for a smooth output path.

    For tracked outputs y = [x, y, z, ψ] [m, m, m, rad; world ENU] that move along a
    path with rates ẏ and ÿ, the state and input of eq. (5) that keep the vehicle on
    it (the path's jerk and snap taken as zero) follow from inverting
    ``ẍ = −g θ``, ``ÿ = g φ``, ``z̈ = Υ₁ / m``, ``ψ̈ = τ_ψ``::

        x_ref = [x, ẋ, y, ẏ, z, ż, ψ, ψ̇, −ẍ / g, 0, ÿ / g, 0]
        u_ref = [m z̈, ψ̈, 0, 0]

    so ``ẋ_ref = A_q x_ref + B_q u_ref`` holds exactly while ÿ is constant.  Both are
    linear in the stacked output derivatives ``Y = [y; ẏ; ÿ]`` (12 entries).

    :param params: the vehicle (mass m [kg], gravity g [m/s²]).
    :return: M_x, shape (12, 12), and M_u, shape (4, 12), with ``x_ref = M_x Y`` and
        ``u_ref = M_u Y``.
    """
    g, p = params.gravity, len(TRACKED_OUTPUT_INDICES)
    m_x = np.zeros((N_STATES, 3 * p))
    m_u = np.zeros((N_CONTROLS, 3 * p))
    rates = {X: X_DOT, Y: Y_DOT, Z: Z_DOT, PSI: PSI_DOT}
    for i, state in enumerate(TRACKED_OUTPUT_INDICES):
        m_x[state, i] = 1.0                  # y
        m_x[rates[state], p + i] = 1.0       # ẏ
    m_x[THETA, 2 * p + 0] = -1.0 / g         # θ = −ẍ / g
    m_x[PHI, 2 * p + 1] = 1.0 / g            # φ = ÿ / g
    m_u[THRUST, 2 * p + 2] = params.mass     # Υ₁ = m z̈
    m_u[TAU_PSI, 2 * p + 3] = 1.0            # τ_ψ = ψ̈
    for matrix in (m_x, m_u):
        matrix.flags.writeable = False
    return m_x, m_u
