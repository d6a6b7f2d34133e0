"""Behaviour of the simulated plant: RK4 at a fixed step, ground contact, failsafe."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from qf_model import (
    N_STATES,
    PHI,
    PHI_DOT,
    PSI,
    PSI_DOT,
    THETA,
    THETA_DOT,
    THRUST,
    X_DOT,
    Y_DOT,
    Z_DOT,
    PlantParameterError,
    QuadcopterParameters,
    X,
    Y,
    Z,
    hover_state,
    linear_model,
    nonlinear_derivative,
    saturate_control,
)
from qf_plant_sim.simulator import (
    FAILSAFE_CLIMB_RATE_KP,
    PlantInputError,
    PlantSimulator,
    failsafe_control,
)

MASSES = (2.0, 3.0)  # kg, formations 1 and 2


def hover_at(z: float = 10.0) -> np.ndarray:
    """Level and at rest at (1, −2, z) m with ψ = 0.7 rad."""
    return hover_state((1.0, -2.0, z), 0.7)


@pytest.mark.parametrize('mass', MASSES)
def test_zero_control_keeps_hover_state_fixed_for_ten_seconds(mass: float) -> None:
    params = QuadcopterParameters(mass=mass)
    start = hover_at()
    sim = PlantSimulator(params, start)
    final = sim.advance(np.zeros(4), 10.0)
    assert sim.time == pytest.approx(10.0, abs=1e-12)
    assert_allclose(final, start, rtol=0.0, atol=1e-9)


@pytest.mark.parametrize('mass', MASSES)
def test_zero_thrust_falls_freely_as_z0_minus_half_g_t_squared(mass: float) -> None:
    params = QuadcopterParameters(mass=mass)
    z0 = 100.0
    sim = PlantSimulator(params, hover_at(z=z0))
    cut = np.array([-mass * params.gravity, 0.0, 0.0, 0.0])  # u = 0
    for _ in range(20):
        state = sim.advance(cut, 0.1)
        t = sim.time
        assert state[Z] == pytest.approx(z0 - 0.5 * params.gravity * t**2, abs=1e-6)
        assert state[Z_DOT] == pytest.approx(-params.gravity * t, abs=1e-6)
    assert_allclose(state[[X, Y]], [1.0, -2.0], atol=1e-12)


def test_linear_and_nonlinear_models_agree_for_small_tilt() -> None:
    params = QuadcopterParameters(mass=2.0)
    start = hover_at()
    start[THETA], start[PHI] = 1e-3, -1e-3
    nonlinear = PlantSimulator(params, start, model='nonlinear').advance(np.zeros(4), 1.0)
    linear = PlantSimulator(params, start, model='linear').advance(np.zeros(4), 1.0)
    # horizontal: sin θ − θ is third order, g θ³ t² / 12 ~ 1e-9 m
    horizontal = [X, X_DOT, Y, Y_DOT]
    assert_allclose(nonlinear[horizontal], linear[horizontal], atol=1e-8)
    # vertical: cos θ cos φ − 1 is second order, g (θ² + φ²) / 2 ≈ 9.8e-6 m/s²
    vertical_acceleration = 0.5 * params.gravity * (1e-3**2 + 1e-3**2)
    assert nonlinear[Z_DOT] - linear[Z_DOT] == pytest.approx(-vertical_acceleration,
                                                                     rel=1e-3)
    angular = slice(PSI, N_STATES)
    assert_allclose(nonlinear[angular], linear[angular], atol=1e-15)
    assert linear[X] == pytest.approx(1.0 - 0.5 * params.gravity * 1e-3, abs=1e-12)


@pytest.mark.parametrize('bad', [float('nan'), float('inf'), -float('inf')])
def test_advance_rejects_non_finite_control(bad: float) -> None:
    sim = PlantSimulator(QuadcopterParameters(mass=2.0), hover_at())
    with pytest.raises(PlantInputError, match='finite'):
        sim.advance(np.array([0.0, bad, 0.0, 0.0]), 0.01)
    assert sim.time == 0.0


def test_advance_rejects_control_of_wrong_shape() -> None:
    sim = PlantSimulator(QuadcopterParameters(mass=2.0), hover_at())
    with pytest.raises(PlantInputError, match=r'expected shape \(4,\) but found \(3,\)'):
        sim.advance(np.zeros(3), 0.01)


def test_unknown_model_is_refused_listing_known_models() -> None:
    with pytest.raises(PlantParameterError, match='known models: linear, nonlinear'):
        PlantSimulator(QuadcopterParameters(mass=2.0), model='euler')


NumpyDerivative = Callable[[np.ndarray, np.ndarray, QuadcopterParameters], np.ndarray]


def numpy_rk4(f: NumpyDerivative, x: np.ndarray, u: np.ndarray, dt: float,
              params: QuadcopterParameters) -> np.ndarray:
    """Classical RK4 on numpy vectors: the simulator's step before it went to plain floats."""
    k1 = f(x, u, params)
    k2 = f(x + (0.5 * dt) * k1, u, params)
    k3 = f(x + (0.5 * dt) * k2, u, params)
    k4 = f(x + dt * k3, u, params)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def matrix_linear_derivative(x: np.ndarray, u: np.ndarray,
                             params: QuadcopterParameters) -> np.ndarray:
    """A_q x_q + B_q sat(Υ) with the matrices of eq. (5)."""
    a, b, _, _ = linear_model(params)
    return a @ x + b @ saturate_control(u, params)


@pytest.mark.parametrize(('model', 'derivative'), [
    ('nonlinear', nonlinear_derivative), ('linear', matrix_linear_derivative)])
def test_plain_float_rk4_flies_the_numpy_rk4_trajectory(model: str,
                                                        derivative: NumpyDerivative) -> None:
    params = QuadcopterParameters(mass=3.0, max_thrust=60.0, max_angular_acceleration=5.0)
    start = hover_state((1.0, -2.0, 500.0), 0.7)  # high enough never to touch the ground
    start[[THETA, PHI, X_DOT, Z_DOT, PSI_DOT]] = (0.2, -0.1, 1.0, -0.5, 0.3)
    sim = PlantSimulator(params, start, model=model, step=0.002)
    reference = start.copy()
    for tick in range(300):  # 3 s at 100 Hz, 5 steps a tick; thrust and torques saturate at times
        t = 0.01 * tick
        control = np.array([40.0 * math.sin(1.3 * t), 8.0 * math.sin(2.1 * t),
                            6.0 * math.cos(1.7 * t), -7.0 * math.sin(0.9 * t)])
        for _ in range(5):
            reference = numpy_rk4(derivative, reference, control, 0.002, params)
        assert_allclose(sim.advance(control, 0.01), reference, rtol=0.0, atol=1e-12)
    assert not sim.on_ground
    assert abs(reference[THETA] - start[THETA]) > 0.1  # the attitude really moved


def test_advance_carries_the_remainder_so_time_stays_exact() -> None:
    params = QuadcopterParameters(mass=2.0)
    control = np.array([0.5, 0.1, -0.2, 0.3])
    chunked = PlantSimulator(params, hover_at(), step=0.002)
    for _ in range(1000):
        chunked.advance(control, 0.003)  # alternately 1 and 2 steps
    whole = PlantSimulator(params, hover_at(), step=0.002)
    whole.advance(control, 3.0)
    assert chunked.time == pytest.approx(3.0, abs=1e-12)
    assert_allclose(chunked.state, whole.state, rtol=0.0, atol=1e-12)
    at_100_hz = PlantSimulator(params, hover_at())
    for _ in range(1000):
        at_100_hz.advance(control, 0.01)
    assert at_100_hz.time == pytest.approx(10.0, abs=1e-12)


def test_ground_stops_a_falling_vehicle_and_holds_it() -> None:
    params = QuadcopterParameters(mass=2.0, ground_height=1.5)
    start = hover_at(z=3.0)
    start[X_DOT], start[Y_DOT] = 2.0, -1.0
    sim = PlantSimulator(params, start)
    state = sim.advance(np.array([-params.hover_thrust, 0.0, 0.0, 0.0]), 2.0)
    assert sim.on_ground
    assert state[Z] == 1.5
    assert_array_equal(state[[X_DOT, Y_DOT, Z_DOT]], np.zeros(3))
    # hover thrust on the ground: stays put
    state = sim.advance(np.zeros(4), 1.0)
    assert state[Z] == 1.5
    assert sim.on_ground


def test_vehicle_lifts_off_the_ground_with_more_than_hover_thrust() -> None:
    params = QuadcopterParameters(mass=3.0)
    sim = PlantSimulator(params)  # at rest on the ground
    assert sim.on_ground
    state = sim.advance(np.array([0.5 * params.hover_thrust, 0.0, 0.0, 0.0]), 1.0)
    assert not sim.on_ground
    assert state[Z] == pytest.approx(0.5 * (0.5 * params.gravity) * 1.0**2, abs=1e-9)


def test_failsafe_levels_descends_at_the_commanded_rate_and_lands() -> None:
    params = QuadcopterParameters(mass=3.0, ground_height=0.5)
    start = hover_at(z=6.0)
    tilted = [THETA, PHI, PSI_DOT, Z_DOT, THETA_DOT]
    start[tilted] = (0.3, -0.2, 0.5, 1.0, -1.0)
    sim = PlantSimulator(params, start)
    sink_rates = []
    for _ in range(2000):  # 20 s at 100 Hz
        control = failsafe_control(sim.state, params, descent_rate=0.5)
        state = sim.advance(control, 0.01)
        if 1.0 < state[Z] - params.ground_height < 4.0:
            sink_rates.append(-state[Z_DOT])
    assert sim.on_ground
    assert state[Z] == 0.5
    assert_allclose(state[[THETA, PHI, THETA_DOT, PHI_DOT, PSI_DOT]],
                    np.zeros(5), atol=1e-3)
    assert_allclose(sink_rates, 0.5, atol=0.01)
    assert control[THRUST] == -params.hover_thrust  # thrust cut, u = 0


def test_failsafe_cuts_thrust_on_the_ground_and_is_pure() -> None:
    params = QuadcopterParameters(mass=2.0)
    on_ground = hover_at(z=0.0)
    before = on_ground.copy()
    control = failsafe_control(on_ground, params)
    assert_array_equal(on_ground, before)
    assert_allclose(control, [-params.hover_thrust, 0.0, 0.0, 0.0], atol=1e-12)
    airborne = failsafe_control(hover_at(z=10.0), params, descent_rate=0.5)
    # level and sinking at 0 m/s: decelerate upward to reach −0.5 m/s, a_z = −k (0.5)
    assert airborne[THRUST] == pytest.approx(params.mass * -FAILSAFE_CLIMB_RATE_KP * 0.5)
