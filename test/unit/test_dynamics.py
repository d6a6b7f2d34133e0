"""Behaviour of the quadcopter plant: eq. (2), its hover linearisation, RK4, ground, failsafe."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from qf_plant_sim import dynamics as dyn
from qf_plant_sim.dynamics import (
    PlantInputError,
    PlantParameterError,
    PlantSimulator,
    QuadcopterParameters,
)

MASSES = (2.0, 3.0)  # kg, formations 1 and 2


def hover_state(x: float = 1.0, y: float = -2.0, z: float = 10.0, psi: float = 0.7) -> np.ndarray:
    state = np.zeros(dyn.N_STATES)
    state[[dyn.X, dyn.Y, dyn.Z, dyn.PSI]] = (x, y, z, psi)
    return state


def test_state_and_control_indices_follow_the_papers_order() -> None:
    states = (dyn.X, dyn.X_DOT, dyn.Y, dyn.Y_DOT, dyn.Z, dyn.Z_DOT,
              dyn.PSI, dyn.PSI_DOT, dyn.THETA, dyn.THETA_DOT, dyn.PHI, dyn.PHI_DOT)
    assert states == tuple(range(dyn.N_STATES))
    controls = (dyn.THRUST, dyn.TAU_PSI, dyn.TAU_THETA, dyn.TAU_PHI)
    assert controls == tuple(range(dyn.N_CONTROLS))
    assert dyn.TRACKED_OUTPUT_INDICES == (dyn.X, dyn.Y, dyn.Z, dyn.PSI)
    assert dyn.MEASURED_OUTPUT_INDICES == (dyn.X, dyn.Y, dyn.Z, dyn.PSI, dyn.THETA, dyn.PHI)


@pytest.mark.parametrize('mass', MASSES)
def test_zero_control_keeps_hover_state_fixed_for_ten_seconds(mass: float) -> None:
    params = QuadcopterParameters(mass=mass)
    start = hover_state()
    sim = PlantSimulator(params, start)
    final = sim.advance(np.zeros(4), 10.0)
    assert sim.time == pytest.approx(10.0, abs=1e-12)
    assert_allclose(final, start, rtol=0.0, atol=1e-9)


@pytest.mark.parametrize('mass', MASSES)
def test_zero_thrust_falls_freely_as_z0_minus_half_g_t_squared(mass: float) -> None:
    params = QuadcopterParameters(mass=mass)
    z0 = 100.0
    sim = PlantSimulator(params, hover_state(z=z0))
    cut = np.array([-mass * params.gravity, 0.0, 0.0, 0.0])  # u = 0
    for _ in range(20):
        state = sim.advance(cut, 0.1)
        t = sim.time
        assert state[dyn.Z] == pytest.approx(z0 - 0.5 * params.gravity * t**2, abs=1e-6)
        assert state[dyn.Z_DOT] == pytest.approx(-params.gravity * t, abs=1e-6)
    assert_allclose(state[[dyn.X, dyn.Y]], [1.0, -2.0], atol=1e-12)


@pytest.mark.parametrize('mass', MASSES)
def test_linear_model_is_the_jacobian_of_the_nonlinear_model_at_hover(mass: float) -> None:
    params = QuadcopterParameters(mass=mass)
    x0, u0, h = hover_state(), np.zeros(4), 1e-6
    jac_x = np.column_stack([
        (dyn.nonlinear_derivative(x0 + h * e, u0, params)
         - dyn.nonlinear_derivative(x0 - h * e, u0, params)) / (2 * h) for e in np.eye(12)])
    jac_u = np.column_stack([
        (dyn.nonlinear_derivative(x0, u0 + h * e, params)
         - dyn.nonlinear_derivative(x0, u0 - h * e, params)) / (2 * h) for e in np.eye(4)])
    model = dyn.linear_model(params)
    assert_allclose(model.A, jac_x, atol=1e-6)
    assert_allclose(model.B, jac_u, atol=1e-6)
    assert model.A[dyn.X_DOT, dyn.THETA] == -params.gravity
    assert model.A[dyn.Y_DOT, dyn.PHI] == params.gravity
    assert model.B[dyn.Z_DOT, dyn.THRUST] == pytest.approx(1.0 / mass)


def test_output_matrix_selects_x_y_z_psi_with_zero_feedthrough() -> None:
    model = dyn.linear_model(QuadcopterParameters(mass=2.0))
    state = np.arange(12.0)
    assert_array_equal(model.C @ state, state[[dyn.X, dyn.Y, dyn.Z, dyn.PSI]])
    assert_array_equal(model.D, np.zeros((4, 4)))
    assert_array_equal(dyn.measured_output_matrix() @ state,
                       state[[dyn.X, dyn.Y, dyn.Z, dyn.PSI, dyn.THETA, dyn.PHI]])


def test_linear_and_nonlinear_models_agree_for_small_tilt() -> None:
    params = QuadcopterParameters(mass=2.0)
    start = hover_state()
    start[dyn.THETA], start[dyn.PHI] = 1e-3, -1e-3
    nonlinear = PlantSimulator(params, start, model='nonlinear').advance(np.zeros(4), 1.0)
    linear = PlantSimulator(params, start, model='linear').advance(np.zeros(4), 1.0)
    # horizontal: sin θ − θ is third order, g θ³ t² / 12 ~ 1e-9 m
    horizontal = [dyn.X, dyn.X_DOT, dyn.Y, dyn.Y_DOT]
    assert_allclose(nonlinear[horizontal], linear[horizontal], atol=1e-8)
    # vertical: cos θ cos φ − 1 is second order, g (θ² + φ²) / 2 ≈ 9.8e-6 m/s²
    vertical_acceleration = 0.5 * params.gravity * (1e-3**2 + 1e-3**2)
    assert nonlinear[dyn.Z_DOT] - linear[dyn.Z_DOT] == pytest.approx(-vertical_acceleration,
                                                                     rel=1e-3)
    angular = slice(dyn.PSI, dyn.N_STATES)
    assert_allclose(nonlinear[angular], linear[angular], atol=1e-15)
    assert linear[dyn.X] == pytest.approx(1.0 - 0.5 * params.gravity * 1e-3, abs=1e-12)


def test_actuator_limits_clip_thrust_to_zero_to_max_and_torques_to_limit() -> None:
    params = QuadcopterParameters(mass=2.0, max_thrust=40.0, max_angular_acceleration=5.0)
    state = hover_state()
    huge = dyn.nonlinear_derivative(state, np.array([1e6, 1e3, -1e3, 1e3]), params)
    at_limit = dyn.nonlinear_derivative(state, np.array([40.0 - 19.62, 5.0, -5.0, 5.0]), params)
    assert_allclose(huge, at_limit, atol=1e-12)
    below_zero = dyn.nonlinear_derivative(state, np.array([-1e6, 0.0, 0.0, 0.0]), params)
    assert below_zero[dyn.Z_DOT] == pytest.approx(-params.gravity, abs=1e-12)


def test_default_max_thrust_is_two_and_a_half_hover_thrusts() -> None:
    params = QuadcopterParameters(mass=3.0)
    assert params.max_thrust == pytest.approx(2.5 * 3.0 * 9.81)


@pytest.mark.parametrize(('field', 'value'), [
    ('mass', 0.0), ('mass', -2.0), ('mass', float('nan')), ('gravity', float('inf')),
    ('max_thrust', 0.0), ('max_angular_acceleration', -1.0), ('ground_height', float('nan')),
])
def test_parameters_reject_invalid_values_naming_the_field(field: str, value: float) -> None:
    kwargs = {'mass': 2.0, field: value}
    with pytest.raises(PlantParameterError, match=field):
        QuadcopterParameters(**kwargs)


@pytest.mark.parametrize('bad', [float('nan'), float('inf'), -float('inf')])
def test_advance_rejects_non_finite_control(bad: float) -> None:
    sim = PlantSimulator(QuadcopterParameters(mass=2.0), hover_state())
    with pytest.raises(PlantInputError, match='finite'):
        sim.advance(np.array([0.0, bad, 0.0, 0.0]), 0.01)
    assert sim.time == 0.0


def test_advance_rejects_control_of_wrong_shape() -> None:
    sim = PlantSimulator(QuadcopterParameters(mass=2.0), hover_state())
    with pytest.raises(PlantInputError, match=r'expected shape \(4,\) but found \(3,\)'):
        sim.advance(np.zeros(3), 0.01)


def test_unknown_model_is_refused_listing_known_models() -> None:
    with pytest.raises(PlantParameterError, match='known models: linear, nonlinear'):
        PlantSimulator(QuadcopterParameters(mass=2.0), model='euler')


def test_advance_carries_the_remainder_so_time_stays_exact() -> None:
    params = QuadcopterParameters(mass=2.0)
    control = np.array([0.5, 0.1, -0.2, 0.3])
    chunked = PlantSimulator(params, hover_state(), step=0.002)
    for _ in range(1000):
        chunked.advance(control, 0.003)  # alternately 1 and 2 steps
    whole = PlantSimulator(params, hover_state(), step=0.002)
    whole.advance(control, 3.0)
    assert chunked.time == pytest.approx(3.0, abs=1e-12)
    assert_allclose(chunked.state, whole.state, rtol=0.0, atol=1e-12)
    at_100_hz = PlantSimulator(params, hover_state())
    for _ in range(1000):
        at_100_hz.advance(control, 0.01)
    assert at_100_hz.time == pytest.approx(10.0, abs=1e-12)


def test_ground_stops_a_falling_vehicle_and_holds_it() -> None:
    params = QuadcopterParameters(mass=2.0, ground_height=1.5)
    start = hover_state(z=3.0)
    start[dyn.X_DOT], start[dyn.Y_DOT] = 2.0, -1.0
    sim = PlantSimulator(params, start)
    state = sim.advance(np.array([-params.hover_thrust, 0.0, 0.0, 0.0]), 2.0)
    assert sim.on_ground
    assert state[dyn.Z] == 1.5
    assert_array_equal(state[[dyn.X_DOT, dyn.Y_DOT, dyn.Z_DOT]], np.zeros(3))
    # hover thrust on the ground: stays put
    state = sim.advance(np.zeros(4), 1.0)
    assert state[dyn.Z] == 1.5
    assert sim.on_ground


def test_vehicle_lifts_off_the_ground_with_more_than_hover_thrust() -> None:
    params = QuadcopterParameters(mass=3.0)
    sim = PlantSimulator(params)  # at rest on the ground
    assert sim.on_ground
    state = sim.advance(np.array([0.5 * params.hover_thrust, 0.0, 0.0, 0.0]), 1.0)
    assert not sim.on_ground
    assert state[dyn.Z] == pytest.approx(0.5 * (0.5 * params.gravity) * 1.0**2, abs=1e-9)


def test_failsafe_levels_descends_at_the_commanded_rate_and_lands() -> None:
    params = QuadcopterParameters(mass=3.0, ground_height=0.5)
    start = hover_state(z=6.0)
    tilted = [dyn.THETA, dyn.PHI, dyn.PSI_DOT, dyn.Z_DOT, dyn.THETA_DOT]
    start[tilted] = (0.3, -0.2, 0.5, 1.0, -1.0)
    sim = PlantSimulator(params, start)
    sink_rates = []
    for _ in range(2000):  # 20 s at 100 Hz
        control = dyn.failsafe_control(sim.state, params, descent_rate=0.5)
        state = sim.advance(control, 0.01)
        if 1.0 < state[dyn.Z] - params.ground_height < 4.0:
            sink_rates.append(-state[dyn.Z_DOT])
    assert sim.on_ground
    assert state[dyn.Z] == 0.5
    assert_allclose(state[[dyn.THETA, dyn.PHI, dyn.THETA_DOT, dyn.PHI_DOT, dyn.PSI_DOT]],
                    np.zeros(5), atol=1e-3)
    assert_allclose(sink_rates, 0.5, atol=0.01)
    assert control[dyn.THRUST] == -params.hover_thrust  # thrust cut, u = 0


def test_failsafe_cuts_thrust_on_the_ground_and_is_pure() -> None:
    params = QuadcopterParameters(mass=2.0)
    on_ground = hover_state(z=0.0)
    before = on_ground.copy()
    control = dyn.failsafe_control(on_ground, params)
    assert_array_equal(on_ground, before)
    assert_allclose(control, [-params.hover_thrust, 0.0, 0.0, 0.0], atol=1e-12)
    airborne = dyn.failsafe_control(hover_state(z=10.0), params, descent_rate=0.5)
    # level and sinking at 0 m/s: decelerate upward to reach −0.5 m/s, a_z = −k (0.5)
    assert airborne[dyn.THRUST] == pytest.approx(params.mass * -dyn.FAILSAFE_CLIMB_RATE_KP * 0.5)
