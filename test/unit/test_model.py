"""Behaviour of the quadcopter model: eq. (2), its hover linearisation, limits, parameters."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import qf_model
from qf_model import (
    MEASURED_OUTPUT_INDICES,
    N_CONTROLS,
    N_STATES,
    PHI,
    PHI_DOT,
    POSITION_INDICES,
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
    PlantParameterError,
    QuadcopterParameters,
    X,
    Y,
    Z,
    hover_state,
    linear_model,
    measured_output_matrix,
    nonlinear_derivative,
)

MASSES = (2.0, 3.0)  # kg, formations 1 and 2


def hover() -> np.ndarray:
    """Level and at rest at (1, −2, 10) m with ψ = 0.7 rad."""
    return hover_state((1.0, -2.0, 10.0), 0.7)


def test_state_and_control_indices_follow_the_papers_order() -> None:
    states = (X, X_DOT, Y, Y_DOT, Z, Z_DOT, PSI, PSI_DOT, THETA, THETA_DOT, PHI, PHI_DOT)
    assert states == tuple(range(N_STATES))
    controls = (THRUST, TAU_PSI, TAU_THETA, TAU_PHI)
    assert controls == tuple(range(N_CONTROLS))
    assert POSITION_INDICES == (X, Y, Z)
    assert TRACKED_OUTPUT_INDICES == (X, Y, Z, PSI)
    assert MEASURED_OUTPUT_INDICES == (X, Y, Z, PSI, THETA, PHI)


def test_hover_state_is_level_at_rest_at_the_position_and_yaw() -> None:
    state = hover_state((1.0, -2.0, 10.0), 0.7)
    expected = np.zeros(N_STATES)
    expected[[X, Y, Z, PSI]] = (1.0, -2.0, 10.0, 0.7)
    assert_array_equal(state, expected)
    at_hover_thrust = nonlinear_derivative(state, np.zeros(N_CONTROLS),
                                           QuadcopterParameters(mass=3.0))
    assert_allclose(at_hover_thrust, np.zeros(N_STATES), atol=1e-12)


@pytest.mark.parametrize('mass', MASSES)
def test_linear_model_is_the_jacobian_of_the_nonlinear_model_at_hover(mass: float) -> None:
    params = QuadcopterParameters(mass=mass)
    x0, u0, h = hover(), np.zeros(4), 1e-6
    jac_x = np.column_stack([
        (nonlinear_derivative(x0 + h * e, u0, params)
         - nonlinear_derivative(x0 - h * e, u0, params)) / (2 * h) for e in np.eye(12)])
    jac_u = np.column_stack([
        (nonlinear_derivative(x0, u0 + h * e, params)
         - nonlinear_derivative(x0, u0 - h * e, params)) / (2 * h) for e in np.eye(4)])
    model = linear_model(params)
    assert_allclose(model.A, jac_x, atol=1e-6)
    assert_allclose(model.B, jac_u, atol=1e-6)
    assert model.A[X_DOT, THETA] == -params.gravity
    assert model.A[Y_DOT, PHI] == params.gravity
    assert model.B[Z_DOT, THRUST] == pytest.approx(1.0 / mass)


def test_output_matrix_selects_x_y_z_psi_with_zero_feedthrough() -> None:
    model = linear_model(QuadcopterParameters(mass=2.0))
    state = np.arange(12.0)
    assert_array_equal(model.C @ state, state[[X, Y, Z, PSI]])
    assert_array_equal(model.D, np.zeros((4, 4)))
    assert_array_equal(measured_output_matrix() @ state,
                       state[[X, Y, Z, PSI, THETA, PHI]])


def test_actuator_limits_clip_thrust_to_zero_to_max_and_torques_to_limit() -> None:
    params = QuadcopterParameters(mass=2.0, max_thrust=40.0, max_angular_acceleration=5.0)
    state = hover()
    huge = nonlinear_derivative(state, np.array([1e6, 1e3, -1e3, 1e3]), params)
    at_limit = nonlinear_derivative(state, np.array([40.0 - 19.62, 5.0, -5.0, 5.0]), params)
    assert_allclose(huge, at_limit, atol=1e-12)
    below_zero = nonlinear_derivative(state, np.array([-1e6, 0.0, 0.0, 0.0]), params)
    assert below_zero[Z_DOT] == pytest.approx(-params.gravity, abs=1e-12)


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


def test_model_package_needs_only_numpy_and_the_shared_checks_no_ros() -> None:
    imported: set[str] = set()
    for source in Path(qf_model.__file__).parent.glob('*.py'):
        for node in ast.walk(ast.parse(source.read_text(encoding='utf-8'))):
            if isinstance(node, ast.Import):
                imported.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                imported.add(node.module)
    outside = {name for name in imported if name.split('.')[0] not in sys.stdlib_module_names}
    assert outside <= {'numpy', 'numpy.typing', 'qf_core.checks'}
