"""The sampled-data loop of the LQR PI law: spectral radius against T, and the rate it needs.

Closed-form checks on an integrator plant, the small-T limit against the design's
continuous eigenvalues, and the quadcopter design: stable at its 100 Hz, unstable at
5 Hz, a minimum stable rate in between.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import qf_model as dyn
from qf_agent.control.lqr_pi import (
    ControlDesignError,
    ControllerInputError,
    LqrPiController,
    design_lqr_pi,
    make_controller,
)
from qf_agent.control.reference_model import ReferenceModel
from qf_agent.control.sampled_stability import (
    BISECTION_TOLERANCE,
    SAFETY_FACTOR,
    closed_loop_matrix,
    longest_stable_period,
    spectral_radius,
    stability_bound,
)

INTEGRATOR = ([[0.0]], [[1.0]], [[1.0]], [[0.0]])  # ẋ = u, y = x
CASES = [("servo", 2.0, False), ("servo", 2.0, True), ("model_following", 3.0, False),
         ("model_following", 3.0, True)]


def integrator_law(period: float = 0.01) -> LqrPiController:
    gains = design_lqr_pi(INTEGRATOR, ReferenceModel.passthrough(1), [1.0], [1.0], 0.0, [0.1])
    return LqrPiController(gains, period)


def quad_law(scheme: str, mass: float, feedforward: bool) -> LqrPiController:
    params = dyn.QuadcopterParameters(mass=mass)
    return make_controller(scheme, dyn.linear_model(params), limits=dyn.control_bounds(params),
                           feedforward=dyn.reference_state_matrices(params) if feedforward
                           else None)


def gains_of(law: LqrPiController) -> tuple[float, float]:
    return float(law.gains.K_I[0, 0]), float(law.gains.K_xq[0, 0])


def test_the_integrator_loop_without_delay_is_the_closed_form_matrix() -> None:
    law = integrator_law()
    k_i, k = gains_of(law)
    for period in (0.01, 0.3, 0.9):
        # e' = e + T x,  x' = x + T u,  u = −k_I e − k x
        expected = np.array([[1.0, period], [-period * k_i, 1.0 - period * k]])
        loop = closed_loop_matrix(law, period, delay=0.0)
        assert spectral_radius(law, period, delay=0.0) == pytest.approx(
            max(abs(np.linalg.eigvals(expected))), rel=1e-12)
        assert np.allclose(np.linalg.eigvals(loop[:2, :2]), np.linalg.eigvals(expected))


def test_the_integrator_loop_goes_unstable_where_jurys_test_says() -> None:
    law = integrator_law()
    k_i, k = gains_of(law)
    # λ² − (2 − T k) λ + (1 − T k + T² k_I): |λ| < 1 while 4 − 2 T k + T² k_I > 0 (λ = −1
    # crossing) and T k − T² k_I > 0 (|λ| = 1 pair): the first of the two roots
    crossings = [(k - math.sqrt(k * k - 4.0 * k_i)) / k_i] if k * k >= 4.0 * k_i else []
    expected = min([*crossings, k / k_i])
    found = longest_stable_period(law, 0.01, delay=0.0)
    assert found == pytest.approx(expected, rel=2 * BISECTION_TOLERANCE)
    assert spectral_radius(law, 0.99 * expected, 0.0) < 1.0 < spectral_radius(
        law, 1.01 * expected, 0.0)


def test_a_whole_period_of_delay_adds_the_held_control_to_the_loop() -> None:
    law = integrator_law()
    k_i, k = gains_of(law)
    period = 0.2
    # ξ = [e, x, u_{k−1}]: e' = e + T x, x' = x + T u_{k−1}, u' = −k_I e − k x
    expected = np.array([[1.0, period, 0.0], [0.0, 1.0, period], [-k_i, -k, 0.0]])
    assert np.allclose(closed_loop_matrix(law, period, delay=1.0), expected, atol=1e-12)
    assert longest_stable_period(law, 0.01) < longest_stable_period(law, 0.01, delay=0.0)


@pytest.mark.parametrize(("scheme", "mass", "feedforward"), CASES)
def test_for_short_periods_the_radius_is_the_designs_slowest_decay(
        scheme: str, mass: float, feedforward: bool) -> None:
    law = quad_law(scheme, mass, feedforward)
    slowest = max(np.real(law.gains.closed_loop_eigenvalues).max(),
                  max(np.real(law.gains.reference_model.eigenvalues), default=-math.inf))
    period = 1e-3
    assert spectral_radius(law, period, delay=0.0) == pytest.approx(
        math.exp(slowest * period), rel=1e-5)


@pytest.mark.parametrize(("scheme", "mass", "feedforward"), CASES)
def test_the_100_hz_design_is_stable_and_5_hz_is_not(scheme: str, mass: float,
                                                     feedforward: bool) -> None:
    law = quad_law(scheme, mass, feedforward)
    assert spectral_radius(law, 0.01) < 1.0
    assert spectral_radius(law, 0.2) > 1.0
    bound = stability_bound(law)
    assert bound.design_period == 0.01 and bound.design_holds
    assert bound.min_stable_rate == pytest.approx(SAFETY_FACTOR / bound.longest_stable_period)
    assert 10.0 < bound.min_stable_rate < 30.0  # about 17 Hz: 8.6 Hz at ρ = 1, times 2
    assert spectral_radius(law, 0.99 * bound.longest_stable_period) < 1.0
    assert spectral_radius(law, 1.01 * bound.longest_stable_period) >= 1.0


def test_the_bound_does_not_depend_on_the_period_the_law_was_built_for() -> None:
    fast, slow = (make_controller("servo", dyn.linear_model(dyn.QuadcopterParameters(2.0)),
                                  period=t) for t in (0.01, 0.05))
    assert stability_bound(slow).longest_stable_period == pytest.approx(
        stability_bound(fast).longest_stable_period, rel=2 * BISECTION_TOLERANCE)
    assert "minimum stable rate 17." in stability_bound(fast).summary()


def test_a_law_unstable_at_its_own_period_is_refused() -> None:
    with pytest.raises(ControlDesignError, match="unstable at its own period 2 s"):
        stability_bound(integrator_law(2.0))


def test_a_delay_outside_one_period_and_a_safety_factor_below_one_are_refused() -> None:
    law = integrator_law()
    with pytest.raises(ControllerInputError, match="0 <= d <= 1"):
        spectral_radius(law, 0.01, delay=1.5)
    with pytest.raises(ControllerInputError, match="safety_factor"):
        stability_bound(law, safety_factor=0.5)
