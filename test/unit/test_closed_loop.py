"""The closed-loop frequency response predicted from the design model (python-control).

Checked against the discrete law at 100 Hz flying the linear plant through a sweep:
the amplitude ratio and phase lag fitted to the simulated output agree with H(jω).
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest
from numpy.testing import assert_allclose

import qf_model as dyn
from qf_agent.control.closed_loop import amplitude_and_lag, frequency_response
from qf_agent.control.lqr_pi import LqrPiController, make_controller
from qf_plant_sim.simulator import PlantSimulator

PERIOD = 0.01  # s
SWEEP_PERIOD = 15.0  # s, the mission's min_sweep_period
AMPLITUDE = 5.0  # m
CASES = [(scheme, ff) for scheme in ('servo', 'model_following') for ff in (False, True)]


Matrices = tuple[np.ndarray, np.ndarray] | None


def setup(scheme: str,
          feedforward: bool) -> tuple[LqrPiController, Matrices, dyn.QuadcopterParameters]:
    params = dyn.QuadcopterParameters(mass=2.0 if scheme == 'servo' else 3.0)
    matrices = dyn.reference_state_matrices(params) if feedforward else None
    controller = make_controller(scheme, dyn.linear_model(params), period=PERIOD,
                                 feedforward=matrices)
    return controller, matrices, params


@pytest.mark.parametrize(('scheme', 'feedforward'), CASES)
def test_integral_action_gives_unit_gain_at_zero_frequency(scheme: str,
                                                           feedforward: bool) -> None:
    controller, matrices, _ = setup(scheme, feedforward)
    response = frequency_response(controller.gains, matrices, 0.0)
    assert_allclose(response, np.eye(4), atol=1e-9)


@cache
def simulated(scheme: str, feedforward: bool) -> tuple[float, float]:
    """(amplitude ratio, phase lag [rad]) of y fitted to a simulated sweep in y."""
    controller, _, params = setup(scheme, feedforward)
    simulator = PlantSimulator(params, dyn.hover_state((0.0, 0.0, 20.0)), model='linear')
    omega = 2.0 * math.pi / SWEEP_PERIOD
    times, ys = [], []
    for k in range(round(6 * SWEEP_PERIOD / PERIOD)):
        t = k * PERIOD
        r = np.array([0.0, AMPLITUDE * math.sin(omega * t), 20.0, 0.0])
        rates = np.array([[0.0, AMPLITUDE * omega * math.cos(omega * t), 0.0, 0.0],
                          [0.0, -AMPLITUDE * omega ** 2 * math.sin(omega * t), 0.0, 0.0]])
        upsilon = controller.update(simulator.state, r, 1, rates)
        simulator.advance(upsilon, PERIOD)
        times.append(t + PERIOD)
        ys.append(simulator.state[dyn.Y])
    t, y = np.array(times), np.array(ys)
    keep = t > 3 * SWEEP_PERIOD  # past the start transient
    basis = np.column_stack([np.sin(omega * t[keep]), np.cos(omega * t[keep]),
                             np.ones(keep.sum())])
    (a, b, _), *_ = np.linalg.lstsq(basis, y[keep], rcond=None)
    return math.hypot(a, b) / AMPLITUDE, -math.atan2(b, a)


@pytest.mark.parametrize(('scheme', 'feedforward'), CASES)
def test_the_prediction_matches_the_discrete_law_on_the_linear_plant(
        scheme: str, feedforward: bool) -> None:
    controller, matrices, _ = setup(scheme, feedforward)
    predicted = amplitude_and_lag(controller.gains, matrices,
                                  2.0 * math.pi / SWEEP_PERIOD, 1)
    measured = simulated(scheme, feedforward)
    assert measured[0] == pytest.approx(predicted[0], abs=0.01)
    assert math.degrees(measured[1]) == pytest.approx(math.degrees(predicted[1]), abs=1.0)


def test_the_papers_law_loses_amplitude_and_lags_and_feedforward_does_not() -> None:
    omega = 2.0 * math.pi / SWEEP_PERIOD
    for scheme in ('servo', 'model_following'):
        paper, _, _ = setup(scheme, False)
        ff, matrices, _ = setup(scheme, True)
        ratio, lag = amplitude_and_lag(paper.gains, None, omega, 1)
        assert math.degrees(lag) > 20.0
        ratio_ff, lag_ff = amplitude_and_lag(ff.gains, matrices, omega, 1)
        assert ratio_ff == pytest.approx(1.0, abs=0.02)
        assert abs(math.degrees(lag_ff)) < 2.0


def test_the_sweep_fit_recovers_a_known_ratio_and_lag() -> None:
    from qf_analysis.sweep import fit_sinusoid, predicted
    omega = 2.0 * math.pi / SWEEP_PERIOD
    tau = np.arange(SWEEP_PERIOD, 3 * SWEEP_PERIOD, 0.1)
    lateral = 0.8 * AMPLITUDE * np.sin(omega * tau - math.radians(30.0)) + 0.3
    ratio, lag = fit_sinusoid(tau, lateral, omega, AMPLITUDE)
    assert ratio == pytest.approx(0.8) and lag == pytest.approx(30.0)
    controller, _, _ = setup('model_following', False)
    expected = amplitude_and_lag(controller.gains, None, omega, 1)
    assert predicted('model_following', 3.0, False, SWEEP_PERIOD) == pytest.approx(
        (expected[0], math.degrees(expected[1])))
