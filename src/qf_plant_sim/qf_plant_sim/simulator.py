"""Simulated quadcopter plant: the paper's model integrated with fixed-step RK4.

The model itself, eq. (2), its hover linearisation and the actuator limits, is
:mod:`qf_model`; this module integrates it with classical RK4 at a fixed step,
keeps the vehicle above the ground, and computes the failsafe control the plant
applies when commands stop arriving.

Pure numerics: no rclpy here.  The plant node only converts messages and calls
:class:`PlantSimulator`.  State x_q, control Υ, units and frames as in
:mod:`qf_model.state`.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from numpy.typing import ArrayLike

from qf_core.checks import FloatArray, finite_number, finite_vector, positive_number
from qf_model import (
    N_CONTROLS,
    N_STATES,
    PHI,
    PHI_DOT,
    PSI_DOT,
    THETA,
    THETA_DOT,
    X_DOT,
    Y_DOT,
    Z_DOT,
    PlantParameterError,
    QuadcopterParameters,
    Z,
    hover_state,
    limited_actuation,
    saturate_control,
)
from qf_model.dynamics import (
    AccelerationModel,
    Accelerations,
    linear_accelerations,
    nonlinear_accelerations,
)

#: Default fixed integration step of :class:`PlantSimulator` [s].
DEFAULT_INTEGRATION_STEP: Final = 0.002


class PlantInputError(ValueError):
    """A state or control vector given to the plant is malformed or not finite."""


#: Registry of plant models by name: each gives the translational accelerations of
#: :func:`_rk4_steps` for an actuation (:data:`qf_model.dynamics.AccelerationModel`).
MODELS: Final[dict[str, AccelerationModel]] = {
    'nonlinear': nonlinear_accelerations,
    'linear': linear_accelerations,
}


def _model_accelerations(model: str) -> AccelerationModel:
    try:
        return MODELS[model]
    except KeyError:
        raise PlantParameterError(
            f'unknown plant model {model!r}; known models: {", ".join(sorted(MODELS))}') from None


def _floats(value: ArrayLike, length: int, name: str) -> list[float]:
    """``value`` as ``length`` finite floats, or :class:`PlantInputError` saying what was found.

    A float array of shape (length,) is checked by the sum of its entries (finite entries
    have a finite sum; an overflow goes to the full check, which then passes); anything
    else by :func:`qf_core.checks.finite_vector`.
    """
    if isinstance(value, np.ndarray) and value.shape == (length,) and value.dtype.kind == 'f':
        values: list[float] = value.tolist()
        if math.isfinite(sum(values)):
            return values
    result: list[float] = finite_vector(value, length, name, PlantInputError).tolist()
    return result


def _rk4_steps(state: list[float], n_steps: int, dt: float, accelerations: Accelerations,
               torques: tuple[float, float, float], drag: tuple[float, float, float, float] | None,
               ground: float, on_ground: bool) -> tuple[list[float], bool]:
    """``n_steps`` classical RK4 steps of ``ẋ = f(x, Υ)``, Υ held, each followed by ground contact.

    ::

        k₁ = f(x, Υ),  k₂ = f(x + dt k₁/2, Υ),  k₃ = f(x + dt k₂/2, Υ),  k₄ = f(x + dt k₃, Υ)
        x(t + dt) ≈ x + dt (k₁ + 2 k₂ + 2 k₃ + k₄) / 6

    with f of both models in the form::

        d/dt [x, y, z] = [ẋ, ẏ, ż],   d/dt [ẋ, ẏ, ż] = a(θ, φ) + k (w − v)
        d/dt [ψ, θ, φ] = [ψ̇, θ̇, φ̇],   d/dt [ψ̇, θ̇, φ̇] = [τ_ψ, τ_θ, τ_φ]

    where only the translational accelerations a (``accelerations``, eq. 2 or its hover
    linearisation) depend on the model, and the drag k (w − v) (k = c_d / m [1/s], w the
    wind [m/s; world ENU]; ``drag`` = (k, w_x, w_y, w_z), None: none) acts while airborne.
    The stages are written out entry by entry on Python floats, in the order of operations
    numpy would use on the vectors (the same numbers, at the cost of twelve scalars rather
    than arrays); the positions of the stages are not formed, as no rate depends on them.
    After each step the rule of :func:`apply_ground_contact` holds the vehicle on the ground
    plane (written out here too, on the floats).

    :param state: x_q [m, m/s, rad, rad/s; world ENU] at the start.
    :param n_steps: steps to take, >= 0.
    :param dt: the step [s].
    :param accelerations: a(θ, φ) [m/s²] for the limited actuation.
    :param torques: (τ_ψ, τ_θ, τ_φ) [rad/s²] of the limited actuation.
    :param ground: height of the ground plane [m; world z].
    :param on_ground: whether the vehicle was on the ground before the first step.
    :return: x_q after the steps, and whether ground contact held it at the last one.
    """
    px, vx, py, vy, pz, vz, ps, ws, pt, wt, pf, wf = state
    t_ps, t_th, t_ph = torques
    half, sixth = 0.5 * dt, dt / 6.0
    # the angular rates under constant torques: (τ + 2τ + 2τ + τ), as RK4 sums the stages
    sum_ps = t_ps + 2.0 * t_ps + 2.0 * t_ps + t_ps
    sum_th = t_th + 2.0 * t_th + 2.0 * t_th + t_th
    sum_ph = t_ph + 2.0 * t_ph + 2.0 * t_ph + t_ph
    k, wind_x, wind_y, wind_z = drag if drag is not None else (0.0, 0.0, 0.0, 0.0)
    for _ in range(n_steps):
        dragged = drag is not None and not on_ground
        # stage 1 at x
        ax1, ay1, az1 = accelerations(pt, pf)
        if dragged:
            ax1 += k * (wind_x - vx)
            ay1 += k * (wind_y - vy)
            az1 += k * (wind_z - vz)
        # stage 2 at x + dt k₁ / 2
        vx2, vy2, vz2 = vx + half * ax1, vy + half * ay1, vz + half * az1
        ws2, wt2, wf2 = ws + half * t_ps, wt + half * t_th, wf + half * t_ph
        ax2, ay2, az2 = accelerations(pt + half * wt, pf + half * wf)
        if dragged:
            ax2 += k * (wind_x - vx2)
            ay2 += k * (wind_y - vy2)
            az2 += k * (wind_z - vz2)
        # stage 3 at x + dt k₂ / 2 (its angular rates are stage 2's: the torques are held)
        vx3, vy3, vz3 = vx + half * ax2, vy + half * ay2, vz + half * az2
        ax3, ay3, az3 = accelerations(pt + half * wt2, pf + half * wf2)
        if dragged:
            ax3 += k * (wind_x - vx3)
            ay3 += k * (wind_y - vy3)
            az3 += k * (wind_z - vz3)
        # stage 4 at x + dt k₃
        vx4, vy4, vz4 = vx + dt * ax3, vy + dt * ay3, vz + dt * az3
        ws4, wt4, wf4 = ws + dt * t_ps, wt + dt * t_th, wf + dt * t_ph
        ax4, ay4, az4 = accelerations(pt + dt * wt2, pf + dt * wf2)
        if dragged:
            ax4 += k * (wind_x - vx4)
            ay4 += k * (wind_y - vy4)
            az4 += k * (wind_z - vz4)
        # x + dt (k₁ + 2 k₂ + 2 k₃ + k₄) / 6
        px = px + sixth * (vx + 2.0 * vx2 + 2.0 * vx3 + vx4)
        py = py + sixth * (vy + 2.0 * vy2 + 2.0 * vy3 + vy4)
        pz = pz + sixth * (vz + 2.0 * vz2 + 2.0 * vz3 + vz4)
        vx = vx + sixth * (ax1 + 2.0 * ax2 + 2.0 * ax3 + ax4)
        vy = vy + sixth * (ay1 + 2.0 * ay2 + 2.0 * ay3 + ay4)
        vz = vz + sixth * (az1 + 2.0 * az2 + 2.0 * az3 + az4)
        ps = ps + sixth * (ws + 2.0 * ws2 + 2.0 * ws2 + ws4)
        pt = pt + sixth * (wt + 2.0 * wt2 + 2.0 * wt2 + wt4)
        pf = pf + sixth * (wf + 2.0 * wf2 + 2.0 * wf2 + wf4)
        ws = ws + sixth * sum_ps
        wt = wt + sixth * sum_th
        wf = wf + sixth * sum_ph
        # ground contact (apply_ground_contact)
        on_ground = pz < ground or (pz == ground and vz <= 0.0)
        if on_ground:
            pz, vz, vx, vy = ground, 0.0, 0.0, 0.0
    return [px, vx, py, vy, pz, vz, ps, ws, pt, wt, pf, wf], on_ground


def apply_ground_contact(state: list[float],
                         params: QuadcopterParameters) -> tuple[list[float], bool]:
    """Keep the vehicle on or above the ground plane.

    If ``z ≤ ground_height`` and ``ż ≤ 0`` the vehicle is on the ground: z is
    set to ``ground_height``, and ż, ẋ and ẏ are set to 0 (no penetration, no
    bounce, no sliding).  Attitude and its rates are left alone.  A vehicle on
    the ground lifts off as soon as its thrust gives ``z̈ > 0``.

    :param state: x_q [m, m/s, rad, rad/s; world ENU].
    :param params: the quadcopter's parameters.
    :return: The corrected state (a new list when corrected) and whether the vehicle is on the
        ground.
    """
    ground = params.ground_height
    if state[Z] < ground or (state[Z] == ground and state[Z_DOT] <= 0.0):
        corrected = list(state)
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

    :param params: the quadcopter's parameters.
    :param initial_state: x_q at time 0 [m, m/s, rad, rad/s; world ENU]; default: at rest on the
        ground at the origin. (shape (12,), optional)
    :param model: Eq. (2) (default) or its hover linearisation.
    :param step: Fixed integration step [s], default 0.002 s.
    :raises PlantParameterError: On an unknown model or a non-positive step.
    :raises PlantInputError: On a malformed initial state.
    """

    def __init__(self, params: QuadcopterParameters, initial_state: ArrayLike | None = None,
                 model: str = 'nonlinear', step: float = DEFAULT_INTEGRATION_STEP) -> None:
        self._accelerations = _model_accelerations(model)
        self._step = positive_number(step, 'step', PlantParameterError)
        self._params = params
        self._model = model
        self._steps_done = 0
        self._pending = 0.0
        self._state = [0.0] * N_STATES  # x_q as plain floats, see _rk4_steps
        self._array = np.zeros(N_STATES)  # the same as an array, for state
        self._on_ground = False
        if initial_state is None:
            initial_state = hover_state((0.0, 0.0, params.ground_height))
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
        return self._array.copy()

    @property
    def on_ground(self) -> bool:
        """Whether ground contact held the vehicle at the last step."""
        return self._on_ground

    def reset(self, state: ArrayLike, time: float = 0.0) -> None:
        """Set x_q and restart the clock at ``time`` [s] (rounded to whole steps).

        Ground contact (:func:`apply_ground_contact`) is applied to the new state.

        :raises PlantInputError: If ``state`` is malformed or not finite.
        """
        vector = finite_vector(state, N_STATES, 'state', PlantInputError)
        finite_number(float(time), 'time', PlantParameterError)
        self._state, self._on_ground = apply_ground_contact(vector.tolist(), self._params)
        self._array = np.array(self._state)
        self._steps_done = round(time / self._step)
        self._pending = 0.0

    def advance(self, control: ArrayLike, duration: float, wind: ArrayLike | None = None,
                drag: float = 0.0) -> FloatArray:
        """Integrate over ``duration`` with Υ held, in whole fixed steps.

        With ``wind`` w [m/s; world ENU] and ``drag`` c_d > 0 [kg/s] the airborne
        vehicle also feels the drag ``F = c_d (w − v)`` on its translation (added to
        ẍ, ẏ, z̈ as F / m; :mod:`qf_plant_sim.disturbance`), w held over the call.

        The number of steps is ``floor((duration + carried) / step)``; the part
        of ``duration`` not covered is carried to the next call, so the
        simulated time stays exact over many calls (e.g. 0.01 s calls with a
        0.002 s step are 5 steps each; 0.003 s calls alternate 1 and 2 steps).

        :param control: Υ = [u − m g [N], τ_ψ, τ_θ, τ_φ [rad/s²]], clipped to the actuator limits
            by the model. (shape (4,))
        :param duration: Time to advance [s], ≥ 0.
        :return: Copy of the state at the new time.
        :raises PlantInputError: If ``control`` is malformed, NaN or infinite, or ``duration`` is
            negative or not finite.
        """
        u = _floats(control, N_CONTROLS, 'control')
        duration = float(duration)
        if not math.isfinite(duration) or duration < 0.0:
            raise PlantInputError(f'duration must be finite and >= 0 but found {duration!r}')
        pending = self._pending + duration
        n_steps = math.floor(pending / self._step + 1e-9)
        self._pending = max(pending - n_steps * self._step, 0.0)
        params = self._params
        actuation = limited_actuation(u, params)  # Υ is held over the call
        _, tau_psi, tau_theta, tau_phi = actuation
        drag_terms = None
        if wind is not None and drag > 0.0:
            w_x, w_y, w_z = _floats(wind, 3, 'wind')
            drag_terms = (float(drag) / params.mass, w_x, w_y, w_z)
        self._state, self._on_ground = _rk4_steps(
            self._state, n_steps, self._step, self._accelerations(actuation, params),
            (tau_psi, tau_theta, tau_phi), drag_terms, params.ground_height, self._on_ground)
        self._steps_done += n_steps
        self._array = np.array(self._state)
        return self._array.copy()


#: Default gains of :func:`failsafe_control`.
FAILSAFE_ATTITUDE_KP: Final = 16.0     # [1/s²]  τ per rad of tilt
FAILSAFE_ATTITUDE_KD: Final = 8.0      # [1/s]   τ per rad/s of tilt rate
FAILSAFE_YAW_RATE_KD: Final = 4.0      # [1/s]   τ_ψ per rad/s of yaw rate
FAILSAFE_CLIMB_RATE_KP: Final = 2.0    # [1/s]   commanded z̈ per m/s of climb-rate error
FAILSAFE_HEIGHT_KP: Final = 0.5        # [1/s]   commanded climb rate per m of height error
FAILSAFE_BRAKE_KV: Final = 1.0         # [1/s]   commanded horizontal deceleration per m/s
FAILSAFE_MAX_TILT: Final = 0.3         # [rad]   largest tilt the brake commands
FAILSAFE_LANDED_TOLERANCE: Final = 0.02  # [m]   height above ground counted as landed


def failsafe_control(state: ArrayLike, params: QuadcopterParameters, descent_rate: float = 0.5, *,
                     hold_altitude: float | None = None,
                     attitude_kp: float = FAILSAFE_ATTITUDE_KP,
                     attitude_kd: float = FAILSAFE_ATTITUDE_KD,
                     yaw_rate_kd: float = FAILSAFE_YAW_RATE_KD,
                     climb_rate_kp: float = FAILSAFE_CLIMB_RATE_KP,
                     height_kp: float = FAILSAFE_HEIGHT_KP,
                     brake_kv: float = FAILSAFE_BRAKE_KV,
                     max_tilt: float = FAILSAFE_MAX_TILT,
                     landed_tolerance: float = FAILSAFE_LANDED_TOLERANCE) -> FloatArray:
    """Control the plant applies when commands stop arriving: brake, hold height or descend.

    ::

        θ* = atan(k_v ẋ / g),   φ* = atan(−k_v ẏ / g)     (|θ*|, |φ*| <= max_tilt)
        τ_θ = −k_p (θ − θ*) − k_d θ̇,   τ_φ = −k_p (φ − φ*) − k_d φ̇,   τ_ψ = −k_ψ ψ̇
        ż* = clip(k_z (z_hold − z), −descent_rate, +descent_rate)   holding z_hold
        ż* = −descent_rate                                           descending
        a_z = k_ż (ż* − ż)                                    [m/s²]
        Υ₁  = m (g + a_z) / max(cos θ cos φ, 0.5) − m g       [N]

    The brake tilts against the horizontal velocity: in eq. (2) ẍ = −u sin θ / m
    and ÿ = u cos θ sin φ / m, so with the tilt-compensated thrust the tilt
    targets give ẍ ≈ −k_v ẋ and ÿ ≈ −k_v ẏ, a first-order stop with time constant
    1/k_v, under the attitude loop (double pole at −k_d/2 = −4 rad/s). The thrust
    is tilt-compensated so the vertical acceleration is ``a_z``. On the ground
    (``z − ground_height ≤ landed_tolerance``) while descending, or holding a
    height on the ground, the thrust is cut, ``Υ₁ = −m g`` (u = 0), and the tilt
    torques keep levelling. The result is clipped to the actuator limits.

    :param state: x_q [m, m/s, rad, rad/s; world ENU]. (shape (12,))
    :param params: the quadcopter's parameters.
    :param descent_rate: Sink rate when descending, and the largest climb or sink rate
        when holding [m/s], > 0.
    :param hold_altitude: z_hold [m; world z] to hold; None: descend and land.
    :param attitude_kp: P gain on pitch and roll [1/s²].
    :param attitude_kd: D gain on pitch and roll [1/s].
    :param yaw_rate_kd: Damping gain on yaw rate [1/s].
    :param climb_rate_kp: Proportional gain on the climb-rate error [1/s].
    :param height_kp: Proportional gain from height error to climb rate [1/s].
    :param brake_kv: Horizontal deceleration per horizontal speed [1/s].
    :param max_tilt: Largest tilt target of the brake [rad].
    :param landed_tolerance: Height above ground below which the vehicle counts as landed [m].
    :return: Υ = [u − m g [N], τ_ψ, τ_θ, τ_φ [rad/s²]].
    """
    x = _floats(state, N_STATES, 'state')
    positive_number(float(descent_rate), 'descent_rate', PlantParameterError)
    m = params.mass
    g = params.gravity
    theta_target = min(max(math.atan(brake_kv * x[X_DOT] / g), -max_tilt), max_tilt)
    phi_target = min(max(math.atan(-brake_kv * x[Y_DOT] / g), -max_tilt), max_tilt)
    tau_theta = -attitude_kp * (x[THETA] - theta_target) - attitude_kd * x[THETA_DOT]
    tau_phi = -attitude_kp * (x[PHI] - phi_target) - attitude_kd * x[PHI_DOT]
    tau_psi = -yaw_rate_kd * x[PSI_DOT]
    ground = params.ground_height
    landing = hold_altitude is None or hold_altitude - ground <= landed_tolerance
    if landing and x[Z] - ground <= landed_tolerance:
        thrust_deviation = -m * g
        tau_theta = -attitude_kp * x[THETA] - attitude_kd * x[THETA_DOT]
        tau_phi = -attitude_kp * x[PHI] - attitude_kd * x[PHI_DOT]
    else:
        if hold_altitude is None:
            climb_rate = -descent_rate
        else:
            climb_rate = min(max(height_kp * (hold_altitude - x[Z]), -descent_rate),
                             descent_rate)
        a_z = climb_rate_kp * (climb_rate - x[Z_DOT])
        tilt = max(math.cos(x[THETA]) * math.cos(x[PHI]), 0.5)
        thrust_deviation = m * (g + a_z) / tilt - m * g
    return saturate_control(np.array([thrust_deviation, tau_psi, tau_theta, tau_phi]), params)
