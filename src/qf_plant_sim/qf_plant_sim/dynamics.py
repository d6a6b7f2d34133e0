"""Quadcopter plant of the paper: nonlinear model (eq. 2), hover linearisation, RK4.

Pure numerics: no rclpy here.  The plant node only converts messages and calls
:class:`PlantSimulator`.

Conventions
-----------
* World frame E is ENU with z up; positions in m, velocities in m/s.
* Euler angles in rad: yaw ψ about z, pitch θ about y, roll φ about x; rates in
  rad/s.
* State vector, in the paper's order (Section 3.1)::

      x_q = [x, ẋ, y, ẏ, z, ż, ψ, ψ̇, θ, θ̇, φ, φ̇]

* Control vector, eq. (3)::

      Υ = [u − m g, τ_ψ, τ_θ, τ_φ]

  ``u − m g`` is the thrust deviation from hover in N; ``τ_ψ, τ_θ, τ_φ`` are
  the angular accelerations of eq. (2) (ψ̈ = τ_ψ, θ̈ = τ_θ, φ̈ = τ_φ) in rad/s².
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Final, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

# State indices.
X: Final = 0            #: x [m; world]
X_DOT: Final = 1        #: ẋ [m/s; world]
Y: Final = 2            #: y [m; world]
Y_DOT: Final = 3        #: ẏ [m/s; world]
Z: Final = 4            #: z [m; world, up]
Z_DOT: Final = 5        #: ż [m/s; world, up]
PSI: Final = 6          #: yaw ψ [rad]
PSI_DOT: Final = 7      #: ψ̇ [rad/s]
THETA: Final = 8        #: pitch θ [rad]
THETA_DOT: Final = 9    #: θ̇ [rad/s]
PHI: Final = 10         #: roll φ [rad]
PHI_DOT: Final = 11     #: φ̇ [rad/s]

# Control indices.
THRUST: Final = 0       #: u − m g [N]
TAU_PSI: Final = 1      #: τ_ψ [rad/s²]
TAU_THETA: Final = 2    #: τ_θ [rad/s²]
TAU_PHI: Final = 3      #: τ_φ [rad/s²]

N_STATES: Final = 12
N_CONTROLS: Final = 4

#: Indices of the tracked outputs [x, y, z, ψ] in the state vector.
TRACKED_OUTPUT_INDICES: Final[tuple[int, ...]] = (X, Y, Z, PSI)
#: Indices of the paper's outputs [x, y, z, ψ, θ, φ] in the state vector.
MEASURED_OUTPUT_INDICES: Final[tuple[int, ...]] = (X, Y, Z, PSI, THETA, PHI)

#: Default fixed integration step of :class:`PlantSimulator` [s].
DEFAULT_INTEGRATION_STEP: Final = 0.002


class PlantParameterError(ValueError):
    """A plant parameter or configuration value is invalid."""


class PlantInputError(ValueError):
    """A state or control vector given to the plant is malformed or not finite."""


@dataclass(frozen=True)
class QuadcopterParameters:
    """Physical parameters and actuator limits of one quadcopter.

    Parameters
    ----------
    mass : float
        Mass m [kg], peripherals included (paper: 2 kg in formation 1, 3 kg in
        formation 2).
    gravity : float
        Gravitational acceleration g [m/s²].
    max_thrust : float or None
        Upper limit of the total rotor thrust u [N]; the lower limit is 0 N
        (rotors cannot push down).  ``None`` means ``2.5 m g``.
    max_angular_acceleration : float
        Limit ``|τ|`` on each of τ_ψ, τ_θ, τ_φ [rad/s²].
    ground_height : float
        Height of the ground plane [m; world, z up]; the vehicle cannot go below it.

    Raises
    ------
    PlantParameterError
        If a value is not finite, or mass, gravity, max_thrust or
        max_angular_acceleration is not strictly positive.
    """

    mass: float
    gravity: float = 9.81
    max_thrust: float | None = None
    max_angular_acceleration: float = 20.0
    ground_height: float = 0.0

    def __post_init__(self) -> None:
        for name in ('mass', 'gravity', 'max_angular_acceleration'):
            _check_positive(name, getattr(self, name))
        _check_finite('ground_height', self.ground_height)
        if self.max_thrust is None:
            object.__setattr__(self, 'max_thrust', 2.5 * self.mass * self.gravity)
        _check_positive('max_thrust', self.max_thrust)

    @property
    def hover_thrust(self) -> float:
        """Thrust m g that balances gravity [N]."""
        return self.mass * self.gravity

    @property
    def thrust_limit(self) -> float:
        """``max_thrust`` as a float [N] (never None after construction)."""
        assert self.max_thrust is not None
        return float(self.max_thrust)


def _check_finite(name: str, value: object) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise PlantParameterError(f'{name} must be a finite number but found {value!r}')


def _check_positive(name: str, value: object) -> None:
    _check_finite(name, value)
    assert isinstance(value, (int, float))
    if value <= 0.0:
        raise PlantParameterError(f'{name} must be strictly positive but found {value!r}')


def _as_vector(value: ArrayLike, length: int, name: str) -> FloatArray:
    """Return ``value`` as a finite float vector of ``length``, else raise PlantInputError."""
    try:
        vector = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise PlantInputError(f'{name} must be numeric: {error}') from None
    if vector.shape != (length,):
        raise PlantInputError(f'{name}: expected shape ({length},) but found {vector.shape}')
    if not np.all(np.isfinite(vector)):
        bad = [i for i in range(length) if not math.isfinite(vector[i])]
        raise PlantInputError(
            f'{name} must be finite but found {vector.tolist()} (non-finite at {bad})')
    return vector


class StateSpaceMatrices(NamedTuple):
    """Continuous-time LTI model ``ẋ = A x + B Υ``, ``y = C x + D Υ`` (eq. 5)."""

    A: FloatArray  #: (n, n) state matrix
    B: FloatArray  #: (n, m) input matrix
    C: FloatArray  #: (p, n) output matrix
    D: FloatArray  #: (p, m) feedthrough matrix


def saturate_control(control: FloatArray, params: QuadcopterParameters) -> FloatArray:
    """Apply the actuator limits to Υ.

    The total thrust ``u = m g + Υ₁`` is clipped to ``[0, max_thrust]`` and each
    torque τ to ``[−max_angular_acceleration, +max_angular_acceleration]``.

    Parameters
    ----------
    control : ndarray, shape (4,)
        Υ = [u − m g [N], τ_ψ, τ_θ, τ_φ [rad/s²]].
    params : QuadcopterParameters

    Returns
    -------
    ndarray, shape (4,)
        The control actually applied, in the same units.
    """
    hover = params.hover_thrust
    limit = params.max_angular_acceleration
    thrust = min(max(hover + float(control[THRUST]), 0.0), params.thrust_limit)
    return np.array([
        thrust - hover,
        min(max(float(control[TAU_PSI]), -limit), limit),
        min(max(float(control[TAU_THETA]), -limit), limit),
        min(max(float(control[TAU_PHI]), -limit), limit),
    ])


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

    Parameters
    ----------
    state : ndarray, shape (12,)
        x_q = [x, ẋ, y, ẏ, z, ż, ψ, ψ̇, θ, θ̇, φ, φ̇] [m, m/s, rad, rad/s; world ENU].
    control : ndarray, shape (4,)
        Υ = [u − m g [N], τ_ψ, τ_θ, τ_φ [rad/s²]].
    params : QuadcopterParameters

    Returns
    -------
    ndarray, shape (12,)
        ẋ_q in the same order [m/s, m/s², rad/s, rad/s²].
    """
    m = params.mass
    limit = params.max_angular_acceleration
    u = min(max(m * params.gravity + float(control[THRUST]), 0.0), params.thrust_limit)
    theta = float(state[THETA])
    phi = float(state[PHI])
    cos_theta = math.cos(theta)
    return np.array([
        state[X_DOT],
        -u * math.sin(theta) / m,
        state[Y_DOT],
        u * cos_theta * math.sin(phi) / m,
        state[Z_DOT],
        u * cos_theta * math.cos(phi) / m - params.gravity,
        state[PSI_DOT],
        min(max(float(control[TAU_PSI]), -limit), limit),
        state[THETA_DOT],
        min(max(float(control[TAU_THETA]), -limit), limit),
        state[PHI_DOT],
        min(max(float(control[TAU_PHI]), -limit), limit),
    ], dtype=float)


def tracked_output_matrix() -> FloatArray:
    """C_q selecting the tracked performance outputs [x, y, z, ψ] (4×12)."""
    return _selection_matrix(TRACKED_OUTPUT_INDICES)


def measured_output_matrix() -> FloatArray:
    """Output matrix of the paper's six outputs [x, y, z, ψ, θ, φ] (6×12).

    Not usable as C_q of the LQR PI design: six tracked outputs exceed the four
    inputs (``p_q ≤ m_q`` in Section 3.2), although the 18×16 matrix of the
    rank test eq. (20) also has rank 16 with it.
    """
    return _selection_matrix(MEASURED_OUTPUT_INDICES)


def _selection_matrix(indices: tuple[int, ...]) -> FloatArray:
    matrix = np.zeros((len(indices), N_STATES))
    for row, index in enumerate(indices):
        matrix[row, index] = 1.0
    return matrix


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

    Parameters
    ----------
    params : QuadcopterParameters

    Returns
    -------
    StateSpaceMatrices
        Read-only matrices (A_q, B_q, C_q, D_q).
    """
    return _linear_model_cached(params)


def linear_derivative(state: FloatArray, control: FloatArray,
                      params: QuadcopterParameters) -> FloatArray:
    """State derivative ``A_q x_q + B_q sat(Υ)`` of the hover linearisation.

    The same actuator limits as :func:`nonlinear_derivative` apply (see
    :func:`saturate_control`), so the two models differ only in the rigid-body
    equations.  Units and order as in :func:`nonlinear_derivative`.
    """
    a, b, _, _ = _linear_model_cached(params)
    return a @ state + b @ saturate_control(control, params)


Derivative = Callable[[FloatArray, FloatArray, QuadcopterParameters], FloatArray]

#: Registry of plant models by name.
MODELS: Final[dict[str, Derivative]] = {
    'nonlinear': nonlinear_derivative,
    'linear': linear_derivative,
}


def _model_derivative(model: str) -> Derivative:
    try:
        return MODELS[model]
    except KeyError:
        raise PlantParameterError(
            f'unknown plant model {model!r}; known models: {", ".join(sorted(MODELS))}') from None


def _rk4(f: Derivative, x: FloatArray, u: FloatArray, dt: float,
         params: QuadcopterParameters) -> FloatArray:
    """One classical fourth-order Runge-Kutta step of ``ẋ = f(x, Υ)`` with Υ held constant.

    ::

        k₁ = f(x, Υ),  k₂ = f(x + dt k₁/2, Υ),  k₃ = f(x + dt k₂/2, Υ),  k₄ = f(x + dt k₃, Υ)
        x(t + dt) ≈ x + dt (k₁ + 2 k₂ + 2 k₃ + k₄) / 6

    No ground contact here; :class:`PlantSimulator` applies it after each step.
    ``x`` is x_q [m, m/s, rad, rad/s; world ENU], ``u`` is Υ, ``dt`` the step [s].
    """
    k1 = f(x, u, params)
    k2 = f(x + (0.5 * dt) * k1, u, params)
    k3 = f(x + (0.5 * dt) * k2, u, params)
    k4 = f(x + dt * k3, u, params)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def apply_ground_contact(state: FloatArray,
                         params: QuadcopterParameters) -> tuple[FloatArray, bool]:
    """Keep the vehicle on or above the ground plane.

    If ``z ≤ ground_height`` and ``ż ≤ 0`` the vehicle is on the ground: z is
    set to ``ground_height``, and ż, ẋ and ẏ are set to 0 (no penetration, no
    bounce, no sliding).  Attitude and its rates are left alone.  A vehicle on
    the ground lifts off as soon as its thrust gives ``z̈ > 0``.

    Parameters
    ----------
    state : ndarray, shape (12,)
        x_q [m, m/s, rad, rad/s; world ENU].
    params : QuadcopterParameters

    Returns
    -------
    tuple of (ndarray, bool)
        The corrected state (a new array when corrected) and whether the
        vehicle is on the ground.
    """
    ground = params.ground_height
    if state[Z] < ground or (state[Z] == ground and state[Z_DOT] <= 0.0):
        corrected = state.copy()
        corrected[Z] = ground
        corrected[Z_DOT] = 0.0
        corrected[X_DOT] = 0.0
        corrected[Y_DOT] = 0.0
        return corrected, True
    return state, False


class PlantSimulator:
    """Fixed-step simulation of one quadcopter with ground contact.

    The control is held constant (zero-order hold) over each call to
    :meth:`advance`; the plant integrates the model with classical RK4 at a
    fixed step and then applies :func:`apply_ground_contact`.

    Parameters
    ----------
    params : QuadcopterParameters
    initial_state : array_like, shape (12,), optional
        x_q at time 0 [m, m/s, rad, rad/s; world ENU]; default: at rest on the
        ground at the origin.
    model : {'nonlinear', 'linear'}
        Eq. (2) (default) or its hover linearisation.
    step : float
        Fixed integration step [s], default 0.002 s.

    Raises
    ------
    PlantParameterError
        On an unknown model or a non-positive step.
    PlantInputError
        On a malformed initial state.
    """

    def __init__(self, params: QuadcopterParameters, initial_state: ArrayLike | None = None,
                 model: str = 'nonlinear', step: float = DEFAULT_INTEGRATION_STEP) -> None:
        self._derivative = _model_derivative(model)
        _check_positive('step', step)
        self._params = params
        self._model = model
        self._step = float(step)
        self._steps_done = 0
        self._pending = 0.0
        self._state = np.zeros(N_STATES)
        self._on_ground = False
        if initial_state is None:
            at_rest = np.zeros(N_STATES)
            at_rest[Z] = params.ground_height
            initial_state = at_rest
        self.reset(initial_state)

    @property
    def params(self) -> QuadcopterParameters:
        """Parameters of the simulated vehicle."""
        return self._params

    @property
    def model(self) -> str:
        """Name of the plant model in use ('nonlinear' or 'linear')."""
        return self._model

    @property
    def step(self) -> float:
        """Fixed integration step [s]."""
        return self._step

    @property
    def time(self) -> float:
        """Simulated time since the last reset [s], an exact multiple of ``step``."""
        return self._steps_done * self._step

    @property
    def state(self) -> FloatArray:
        """Copy of x_q [m, m/s, rad, rad/s; world ENU]."""
        return self._state.copy()

    @property
    def on_ground(self) -> bool:
        """Whether ground contact held the vehicle at the last step."""
        return self._on_ground

    def reset(self, state: ArrayLike, time: float = 0.0) -> None:
        """Set x_q and restart the clock at ``time`` [s] (rounded to whole steps).

        Ground contact (:func:`apply_ground_contact`) is applied to the new state.

        Raises
        ------
        PlantInputError
            If ``state`` is malformed or not finite.
        """
        vector = _as_vector(state, N_STATES, 'state')
        _check_finite('time', float(time))
        self._state, self._on_ground = apply_ground_contact(vector.copy(), self._params)
        self._steps_done = round(time / self._step)
        self._pending = 0.0

    def advance(self, control: ArrayLike, duration: float) -> FloatArray:
        """Integrate over ``duration`` with Υ held, in whole fixed steps.

        The number of steps is ``floor((duration + carried) / step)``; the part
        of ``duration`` not covered is carried to the next call, so the
        simulated time stays exact over many calls (e.g. 0.01 s calls with a
        0.002 s step are 5 steps each; 0.003 s calls alternate 1 and 2 steps).

        Parameters
        ----------
        control : array_like, shape (4,)
            Υ = [u − m g [N], τ_ψ, τ_θ, τ_φ [rad/s²]], clipped to the actuator
            limits by the model.
        duration : float
            Time to advance [s], ≥ 0.

        Returns
        -------
        ndarray, shape (12,)
            Copy of the state at the new time.

        Raises
        ------
        PlantInputError
            If ``control`` is malformed, NaN or infinite, or ``duration`` is
            negative or not finite.
        """
        u = _as_vector(control, N_CONTROLS, 'control')
        duration = float(duration)
        if not math.isfinite(duration) or duration < 0.0:
            raise PlantInputError(f'duration must be finite and >= 0 but found {duration!r}')
        pending = self._pending + duration
        n_steps = math.floor(pending / self._step + 1e-9)
        self._pending = max(pending - n_steps * self._step, 0.0)
        state = self._state
        on_ground = self._on_ground
        for _ in range(n_steps):
            state = _rk4(self._derivative, state, u, self._step, self._params)
            state, on_ground = apply_ground_contact(state, self._params)
        self._state = state
        self._on_ground = on_ground
        self._steps_done += n_steps
        return state.copy()


#: Default gains of :func:`failsafe_control`.
FAILSAFE_ATTITUDE_KP: Final = 16.0     # [1/s²]  τ per rad of tilt
FAILSAFE_ATTITUDE_KD: Final = 8.0      # [1/s]   τ per rad/s of tilt rate
FAILSAFE_YAW_RATE_KD: Final = 4.0      # [1/s]   τ_ψ per rad/s of yaw rate
FAILSAFE_CLIMB_RATE_KP: Final = 2.0    # [1/s]   commanded z̈ per m/s of climb-rate error
FAILSAFE_LANDED_TOLERANCE: Final = 0.02  # [m]   height above ground counted as landed


def failsafe_control(state: ArrayLike, params: QuadcopterParameters, descent_rate: float = 0.5, *,
                     attitude_kp: float = FAILSAFE_ATTITUDE_KP,
                     attitude_kd: float = FAILSAFE_ATTITUDE_KD,
                     yaw_rate_kd: float = FAILSAFE_YAW_RATE_KD,
                     climb_rate_kp: float = FAILSAFE_CLIMB_RATE_KP,
                     landed_tolerance: float = FAILSAFE_LANDED_TOLERANCE) -> FloatArray:
    """Control the plant applies when commands stop arriving: level, descend, land.

    ::

        τ_θ = −k_p θ − k_d θ̇,    τ_φ = −k_p φ − k_d φ̇,    τ_ψ = −k_ψ ψ̇
        a_z = k_ż (−descent_rate − ż)                         [m/s²]
        Υ₁  = m (g + a_z) / max(cos θ cos φ, 0.5) − m g       [N]

    The thrust is tilt-compensated so the vertical acceleration is ``a_z``
    while the attitude levels.  Once on the ground
    (``z − ground_height ≤ landed_tolerance``) the thrust is cut,
    ``Υ₁ = −m g`` (u = 0), and the tilt torques keep levelling.  Horizontal
    velocity is not controlled.  The result is clipped to the actuator limits.

    Parameters
    ----------
    state : array_like, shape (12,)
        x_q [m, m/s, rad, rad/s; world ENU].
    params : QuadcopterParameters
    descent_rate : float
        Commanded sink rate [m/s], > 0.
    attitude_kp, attitude_kd : float
        PD gains on pitch and roll [1/s², 1/s].
    yaw_rate_kd : float
        Damping gain on yaw rate [1/s].
    climb_rate_kp : float
        Proportional gain on the climb-rate error [1/s].
    landed_tolerance : float
        Height above ground below which the vehicle counts as landed [m].

    Returns
    -------
    ndarray, shape (4,)
        Υ = [u − m g [N], τ_ψ, τ_θ, τ_φ [rad/s²]].
    """
    x = _as_vector(state, N_STATES, 'state')
    _check_positive('descent_rate', float(descent_rate))
    m = params.mass
    g = params.gravity
    tau_theta = -attitude_kp * x[THETA] - attitude_kd * x[THETA_DOT]
    tau_phi = -attitude_kp * x[PHI] - attitude_kd * x[PHI_DOT]
    tau_psi = -yaw_rate_kd * x[PSI_DOT]
    if x[Z] - params.ground_height <= landed_tolerance:
        thrust_deviation = -m * g
    else:
        a_z = climb_rate_kp * (-descent_rate - x[Z_DOT])
        tilt = max(math.cos(x[THETA]) * math.cos(x[PHI]), 0.5)
        thrust_deviation = m * (g + a_z) / tilt - m * g
    return saturate_control(np.array([thrust_deviation, tau_psi, tau_theta, tau_phi]), params)
