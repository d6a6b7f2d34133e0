"""The law and the plant step compute once what does not change, and check at the boundary.

The per-period maths of :class:`LqrPiController` is one matrix per number of periods held,
and the plant's RK4 is written out on floats; these tests check both against the
matrices and the vector RK4 they replace, closed-form where there is one.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from numpy.testing import assert_allclose

import qf_model as dyn
from qf_agent import agent_core
from qf_agent.control import lqr_pi
from qf_agent.control.lqr_pi import ControllerInputError, make_controller
from qf_plant_sim.simulator import PlantSimulator

PERIOD = 0.01  # s


def hover(x: float, y: float, z: float) -> np.ndarray:
    return dyn.hover_state((x, y, z))


def test_a_design_checks_the_plant_matrices_once(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []
    check = lqr_pi.check_plant_matrices

    def counted(plant: lqr_pi.PlantMatrices) -> tuple[np.ndarray, ...]:
        calls.append(1)
        return check(plant)

    monkeypatch.setattr(lqr_pi, "check_plant_matrices", counted)
    model = dyn.linear_model(dyn.QuadcopterParameters(mass=2.0))
    for scheme in ("servo", "model_following"):
        calls.clear()
        make_controller(scheme, model)
        assert len(calls) == 1, scheme
    calls.clear()
    lqr_pi.design_lqr_pi(model, lqr_pi.reference_model_for("servo", 4),
                         lqr_pi.DEFAULT_Q_INTEGRAL, lqr_pi.DEFAULT_Q_PLANT,
                         lqr_pi.DEFAULT_Q_REFERENCE, lqr_pi.DEFAULT_R_CONTROL)
    assert len(calls) == 1


@pytest.mark.parametrize("periods", [1, 3, 10])
def test_a_feedforward_update_over_n_periods_is_the_exact_hold_of_the_generator(
        periods: int) -> None:
    params = dyn.QuadcopterParameters(mass=3.0)
    law = make_controller("model_following", dyn.linear_model(params), period=PERIOD,
                          feedforward=dyn.reference_state_matrices(params))
    start = hover(1.0, 2.0, 10.0)
    law.reset(start)
    e_y, x_r = law.integrated_error, law.reference_state
    r = np.array([4.0, 2.0, 12.0, 0.1])
    rates = np.array([[1.0, 0.5, 0.0, 0.0], [0.2, -0.1, 0.0, 0.0]])
    generator = law.gains.reference_model.generator(True)
    u = np.concatenate([r, rates.reshape(-1)])
    y = generator.C @ x_r + generator.D @ u  # [y_r; ẏ_r; ÿ_r]
    m_x, m_u = dyn.reference_state_matrices(params)
    gains = law.gains
    expected = m_u @ y - gains.K_I @ e_y - gains.K_xq @ (start - m_x @ y)
    upsilon = law.update(start, r, periods, rates)
    assert_allclose(upsilon, expected, atol=1e-9)
    hold = generator.discretise(periods * PERIOD)
    x_next, y_r_integral = hold.advance(x_r, u)
    assert_allclose(law.reference_state, x_next, atol=1e-12)
    y_q = dyn.linear_model(params).C @ start
    assert_allclose(law.integrated_error, e_y + y_q * periods * PERIOD - y_r_integral,
                    atol=1e-12)
    assert_allclose(law.reference_output, y[:4], atol=1e-12)


def test_the_hold_of_a_number_of_periods_is_built_the_first_time_it_occurs() -> None:
    law = make_controller("servo", dyn.linear_model(dyn.QuadcopterParameters(mass=2.0)))
    state, r = hover(0.0, 0.0, 10.0), np.array([1.0, 0.0, 10.0, 0.0])
    law.update(state, r, 2)
    built = law._maps[2]
    law.update(state, r, 2)
    assert law._maps[2] is built
    assert sorted(law._maps) == [1, 2]


def test_finite_entries_whose_sum_overflows_pass_the_one_sum_check() -> None:
    big = np.array([1e308, 1e308, 0.0])  # finite entries, an infinite sum
    assert_allclose(lqr_pi._finite(big, 3, "v"), big)
    with pytest.raises(ControllerInputError, match=r"v must be finite .* at \[1\]"):
        lqr_pi._finite(np.array([1.0, np.nan, 0.0]), 3, "v")
    with pytest.raises(ControllerInputError, match=r"v: expected shape \(3,\) but found \(2,\)"):
        lqr_pi._finite(np.zeros(2), 3, "v")
    assert_allclose(lqr_pi._finite([1, 2, 3], 3, "v"), [1.0, 2.0, 3.0])  # not an array: cast


def test_the_position_slice_of_the_agent_picks_the_position_indices() -> None:
    state = np.arange(dyn.N_STATES, dtype=float)
    assert state[agent_core._POSITION].tolist() == [float(i) for i in dyn.POSITION_INDICES]


# -- the plant ------------------------------------------------------------------------------

Derivative = Callable[[np.ndarray, np.ndarray, dyn.QuadcopterParameters], np.ndarray]


def with_drag(f: Derivative, wind: np.ndarray, k: float) -> Derivative:
    """f plus the drag acceleration k (w − v) on the velocities, as numpy vectors."""
    def rates(x: np.ndarray, u: np.ndarray, params: dyn.QuadcopterParameters) -> np.ndarray:
        out = f(x, u, params)
        out[[dyn.X_DOT, dyn.Y_DOT, dyn.Z_DOT]] += k * (wind - x[[dyn.X_DOT, dyn.Y_DOT, dyn.Z_DOT]])
        return out
    return rates


def linear_derivative(x: np.ndarray, u: np.ndarray,
                      params: dyn.QuadcopterParameters) -> np.ndarray:
    a, b, _, _ = dyn.linear_model(params)
    return a @ x + b @ dyn.saturate_control(u, params)


@pytest.mark.parametrize(("model", "derivative"), [
    ("nonlinear", dyn.nonlinear_derivative), ("linear", linear_derivative)])
def test_the_written_out_rk4_flies_the_vector_rk4_in_wind(model: str,
                                                          derivative: Derivative) -> None:
    params = dyn.QuadcopterParameters(mass=2.0, max_angular_acceleration=5.0)
    start = dyn.hover_state((1.0, -2.0, 300.0), 0.7)
    start[[dyn.THETA, dyn.PHI, dyn.X_DOT, dyn.Z_DOT, dyn.PSI_DOT]] = (0.2, -0.1, 1.0, -0.5, 0.3)
    wind, drag = np.array([3.0, -2.0, 0.5]), 0.8  # [m/s], c_d [kg/s]
    f = with_drag(derivative, wind, drag / params.mass)
    sim = PlantSimulator(params, start, model=model)
    reference = start.copy()
    h = 0.002
    for tick in range(200):
        u = np.array([8.0 * np.sin(0.7 * tick * PERIOD), 6.0, -7.0 * np.cos(tick * PERIOD), 2.0])
        for _ in range(5):
            k1 = f(reference, u, params)
            k2 = f(reference + 0.5 * h * k1, u, params)
            k3 = f(reference + 0.5 * h * k2, u, params)
            k4 = f(reference + h * k3, u, params)
            reference = reference + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        assert_allclose(sim.advance(u, PERIOD, wind, drag), reference, rtol=0.0, atol=1e-10)


def test_a_control_whose_entries_are_finite_but_sum_to_infinity_is_flown() -> None:
    params = dyn.QuadcopterParameters(mass=2.0)
    sim = PlantSimulator(params, hover(0.0, 0.0, 10.0))
    state = sim.advance(np.array([1e308, 1e308, 0.0, 0.0]), PERIOD)  # saturated, not refused
    assert np.all(np.isfinite(state)) and state[dyn.Z_DOT] > 0.0
