"""Behaviour of the reference model of eq. (4)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from qf_agent.control.lqr_pi import ControlDesignError
from qf_agent.control.reference_model import (
    ControllerInputError,
    ReferenceModel,
    ReferenceModelError,
)


def test_passthrough_has_no_states_and_outputs_the_command() -> None:
    model = ReferenceModel.passthrough(4)
    r = np.array([10.0, -5.0, 3.0, 0.5])
    assert model.n_states == 0
    assert model.n_outputs == 4
    assert model.is_passthrough
    assert_array_equal(model.D_r, np.eye(4))
    assert_array_equal(model.output(np.zeros(0), r), r)
    assert model.steady_state(r).shape == (0,)
    x_next, integral = model.advance(np.zeros(0), r, 0.01)
    assert x_next.shape == (0,)
    assert_allclose(integral, r * 0.01, rtol=1e-15)


def test_from_poles_places_the_requested_poles_on_every_output() -> None:
    model = ReferenceModel.from_poles((-1.0, -2.0), 4)
    assert model.n_states == 8
    assert_allclose(np.sort(model.eigenvalues.real), np.repeat([-2.0, -1.0], 4), atol=1e-9)
    # block-diagonal: output i depends only on states 2i, 2i+1
    assert_array_equal(model.C_r, np.kron(np.eye(4), [[1.0, 0.0]]))
    assert_allclose(model.A_r[:2, :2], [[0.0, 1.0], [-2.0, -3.0]], atol=1e-12)
    assert_allclose(model.dc_gain(), np.eye(4), atol=1e-12)


def test_from_poles_accepts_one_pair_per_output_and_complex_pairs() -> None:
    poles = [(-1.0, -1.0), (-2 + 1j, -2 - 1j), (-0.5, -3.0), (-4.0, -4.0)]
    model = ReferenceModel.from_poles(poles, 4)
    for i, pair in enumerate(poles):
        block = model.A_r[2 * i:2 * i + 2, 2 * i:2 * i + 2]
        assert_allclose(np.sort_complex(np.linalg.eigvals(block)), np.sort_complex(np.array(pair)),
                        atol=1e-6)
    assert_allclose(model.dc_gain(), np.eye(4), atol=1e-12)


@pytest.mark.parametrize('poles', [(0.5, -1.0), (0.0, -1.0), (1j, -1j)])
def test_from_poles_refuses_a_model_that_is_not_hurwitz(poles: tuple[complex, complex]) -> None:
    with pytest.raises(ReferenceModelError, match='Hurwitz.*eigenvalues'):
        ReferenceModel.from_poles(poles, 4)


def test_non_hurwitz_matrices_are_refused_as_a_control_design_error() -> None:
    double_integrator = np.array([[0.0, 1.0], [0.0, 0.0]])
    with pytest.raises(ControlDesignError, match='must be Hurwitz'):
        ReferenceModel(double_integrator, np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]),
                       np.zeros((1, 1)))


def test_inconsistent_shapes_are_refused_saying_what_was_expected() -> None:
    with pytest.raises(ReferenceModelError, match=r'B_r: expected \(2, 1\) but found \(2, 2\)'):
        ReferenceModel(-np.eye(2), np.ones((2, 2)), np.ones((1, 2)), np.zeros((1, 1)))
    with pytest.raises(ReferenceModelError, match=r'expected \(2,\) or \(4, 2\)'):
        ReferenceModel.from_poles((-1.0, -2.0, -3.0), 4)
    with pytest.raises(ReferenceModelError, match='conjugate'):
        ReferenceModel.from_poles((-1 + 1j, -2 - 1j), 4)


def test_step_matches_the_closed_form_critically_damped_response() -> None:
    a = 1.5
    model = ReferenceModel.from_poles((-a, -a), 1)
    x, integral, dt = model.steady_state([0.0]), 0.0, 0.01
    for k in range(1, 501):
        x, piece = model.advance(x, [1.0], dt)
        integral += piece[0]
        t = k * dt
        y = model.output(x, [1.0])[0]
        assert y == pytest.approx(1.0 - (1.0 + a * t) * np.exp(-a * t), abs=1e-12)
    expected_integral = t - 2.0 / a + np.exp(-a * t) * (t + 2.0 / a)
    assert integral == pytest.approx(expected_integral, abs=1e-11)
    assert_allclose(model.step(model.steady_state([0.0]), [1.0], 0.02),
                    model.step(model.step(model.steady_state([0.0]), [1.0], 0.01), [1.0], 0.01),
                    atol=1e-14)


def test_steady_state_is_an_equilibrium_with_output_equal_to_the_command() -> None:
    model = ReferenceModel.from_poles((-0.8, -1.2), 4)
    r = np.array([12.0, -7.0, 30.0, 0.4])
    x_r = model.steady_state(r)
    assert_allclose(model.derivative(x_r, r), np.zeros(8), atol=1e-12)
    assert_allclose(model.output(x_r, r), r, atol=1e-12)
    assert_allclose(model.step(x_r, r, 0.37), x_r, atol=1e-12)


def test_non_finite_command_is_refused() -> None:
    model = ReferenceModel.from_poles((-1.0, -1.0), 4)
    with pytest.raises(ControllerInputError, match='r must be finite'):
        model.step(np.zeros(8), [0.0, np.nan, 0.0, 0.0], 0.01)
    with pytest.raises(ControllerInputError, match=r'x_r: expected shape \(8,\) but found \(4,\)'):
        model.output(np.zeros(4), np.zeros(4))


def test_zero_order_hold_computed_once_advances_like_the_exact_step() -> None:
    model = ReferenceModel.from_poles((-0.8, -1.2), 4)
    hold = model.discretise(0.01)
    x_r, r = model.steady_state([1.0, 2.0, 3.0, 0.1]), np.array([4.0, -2.0, 8.0, 0.3])
    x_next, integral = hold.advance(x_r, r)
    expected_next, expected_integral = model.advance(x_r, r, 0.01)
    assert hold.period == 0.01
    assert_allclose(x_next, expected_next, atol=1e-15)
    assert_allclose(integral, expected_integral, atol=1e-15)


def test_zero_order_hold_refuses_a_period_that_is_not_positive() -> None:
    model = ReferenceModel.passthrough(4)
    with pytest.raises(ControllerInputError, match='period must be strictly positive'):
        model.discretise(0.0)
    with pytest.raises(ControllerInputError, match='period must be a finite number'):
        model.discretise(float('nan'))
