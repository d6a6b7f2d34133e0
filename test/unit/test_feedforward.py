"""Command feed-forward: reference state from the design model, generator, law, guidance.

Closed-loop figures come from the controller at 100 Hz against the NONLINEAR plant
(``PlantSimulator``, RK4 at 2 ms), with the actuator guard on as the agents fly.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import qf_model as dyn
from qf_agent.control.lqr_pi import make_controller
from qf_agent.control.reference_model import ReferenceGenerator, ReferenceModel
from qf_agent.failover.source_selection import Command
from qf_agent.guidance import SlotGuidance
from qf_plant_sim.simulator import PlantSimulator

PERIOD = 0.01  # s
SPEED = 3.0  # m/s, the leader speed
JOIN, TRACK = 20.0, 25.0  # s
MASS = {'servo': 2.0, 'model_following': 3.0}


def test_reference_state_keeps_the_linear_model_on_a_constant_acceleration_path() -> None:
    params = dyn.QuadcopterParameters(mass=3.0)
    a, b, _, _ = dyn.linear_model(params)
    m_x, m_u = dyn.reference_state_matrices(params)
    y0, v, acc = np.array([1.0, -2.0, 5.0, 0.3]), np.array([3.0, 1.0, -0.5, 0.1]), \
        np.array([0.4, -0.7, 0.2, 0.0])
    for t in (0.0, 1.5, 4.0):
        y, dy = y0 + v * t + 0.5 * acc * t * t, v + acc * t
        stacked = np.concatenate([y, dy, acc])
        x_ref, u_ref = m_x @ stacked, m_u @ stacked
        rate = m_x @ np.concatenate([dy, acc, np.zeros(4)])  # d/dt x_ref, jerk 0
        assert_allclose(a @ x_ref + b @ u_ref, rate, atol=1e-12)
    assert x_ref[dyn.THETA] == pytest.approx(-0.4 / params.gravity)
    assert u_ref[dyn.THRUST] == pytest.approx(3.0 * 0.2)


def test_generator_without_feedforward_is_the_papers_reference_model() -> None:
    model = ReferenceModel.from_poles((-0.8, -0.8), 4)
    generator = ReferenceGenerator.of(model, feedforward=False)
    x_r, r = np.arange(8.0), np.array([1.0, 2.0, 3.0, 0.5])
    u = generator.inputs(r, np.ones((2, 4)))  # the rates are ignored
    assert_array_equal(u[4:], 0.0)
    assert_allclose(generator.A @ x_r + generator.B @ u, model.derivative(x_r, r))
    assert_allclose(generator.outputs(x_r, u)[:4], model.output(x_r, r))


def test_feedforward_generator_follows_a_ramp_without_lag_and_a_step_without_overshoot() -> None:
    model = ReferenceModel.from_poles((-0.8, -0.8), 4)
    generator = ReferenceGenerator.of(model, feedforward=True)
    hold = generator.discretise(PERIOD)
    x_r, peak = np.zeros(8), 0.0
    for _ in range(round(15.0 / PERIOD)):  # step of 10 m in x at rest: the join
        u = generator.inputs(np.array([10.0, 0, 0, 0]), np.zeros((2, 4)))
        x_r, _ = hold.advance(x_r, u)
        peak = max(peak, generator.outputs(x_r, u)[0])
    assert peak <= 10.0 + 1e-9  # 0 % overshoot, as the paper's model
    assert generator.outputs(x_r, u)[0] == pytest.approx(10.0, abs=0.01)
    for k in range(round(20.0 / PERIOD)):  # then a 3 m/s ramp in x
        t = k * PERIOD
        u = generator.inputs(np.array([10.0 + SPEED * t, 0, 0, 0]),
                             np.array([[SPEED, 0, 0, 0], [0, 0, 0, 0]]))
        x_r, _ = hold.advance(x_r, u)
    outputs = generator.outputs(x_r, u)
    assert outputs[0] == pytest.approx(10.0 + SPEED * (t + PERIOD), abs=0.05)
    assert outputs[4] == pytest.approx(SPEED, abs=1e-3)


def test_feedforward_needs_a_model_whose_states_are_outputs_and_rates() -> None:
    first_order = ReferenceModel(-np.eye(4), np.eye(4), np.eye(4), np.zeros((4, 4)))
    with pytest.raises(ValueError, match='outputs and their rates'):
        ReferenceGenerator.of(first_order, feedforward=True)


@cache
def fly(scheme: str, feedforward: bool) -> tuple[float, float, float]:
    """Join from the ground, then a 3 m/s leg in x: (steady error [m], peak error on the leg
    [m], join overshoot [%] in z) on the nonlinear plant."""
    params = dyn.QuadcopterParameters(mass=MASS[scheme])
    controller = make_controller(
        scheme, dyn.linear_model(params), period=PERIOD, limits=dyn.control_bounds(params),
        feedforward=dyn.reference_state_matrices(params) if feedforward else None)
    simulator = PlantSimulator(params, dyn.hover_state((-4.0, 3.0, 0.0)), model='nonlinear')
    start = np.array([0.0, 0.0, 10.0, 0.0])
    heights, errors = [], []
    for k in range(round((JOIN + TRACK) / PERIOD)):
        t = k * PERIOD
        moving = t >= JOIN
        r = start + np.array([SPEED * (t - JOIN), 0, 0, 0]) if moving else start
        rates = np.array([[SPEED if moving else 0.0, 0, 0, 0], [0, 0, 0, 0]])
        upsilon = controller.update(simulator.state, r, 1, rates)
        simulator.advance(upsilon, PERIOD)
        position = simulator.state[list(dyn.POSITION_INDICES)]
        if moving:
            errors.append(float(np.linalg.norm(position - (r[:3] + [SPEED * PERIOD, 0, 0]))))
        else:
            heights.append(float(position[2]))
    steady = np.array(errors[round(10.0 / PERIOD):])  # 10 s after the speed step
    return (float(np.sqrt(np.mean(steady ** 2))), max(errors),
            100.0 * (max(heights) - 10.0) / 10.0)


@pytest.mark.parametrize('scheme', sorted(MASS))
def test_feedforward_tracks_a_3_m_s_slot_without_the_papers_lag(scheme: str) -> None:
    steady_ff, peak_ff, _ = fly(scheme, True)
    steady_paper, _, _ = fly(scheme, False)
    assert steady_ff < 0.1, f'{scheme}: steady error {steady_ff:.3f} m with feed-forward'
    assert steady_paper > 5.0, f'{scheme}: the paper law lags {steady_paper:.3f} m'
    assert peak_ff < 2.0  # the transient of the velocity step at the leg start


@pytest.mark.parametrize('scheme', sorted(MASS))
def test_the_join_keeps_its_overshoot_with_feedforward(scheme: str) -> None:
    _, _, overshoot_ff = fly(scheme, True)
    _, _, overshoot_paper = fly(scheme, False)
    assert overshoot_ff <= max(overshoot_paper, 0.0) + 0.5
    if scheme == 'model_following':
        assert overshoot_ff <= 0.0 + 1e-6


def test_without_feedforward_the_rates_change_nothing() -> None:
    params = dyn.QuadcopterParameters(mass=2.0)
    runs = []
    for rates in (None, np.ones((2, 4))):
        controller = make_controller('model_following', dyn.linear_model(params))
        state = dyn.hover_state((1.0, 2.0, 3.0))
        runs.append([controller.update(state, np.array([4.0, 5.0, 6.0, 0.1]), 1, rates)
                     for _ in range(5)])
    assert_array_equal(np.array(runs[0]), np.array(runs[1]))


def command(velocity: tuple[float, float, float],
            acceleration: tuple[float, float, float]) -> Command:
    return Command(station='formation1/ground_station', seq=1, phase='sweep', mission_time=3.0,
                   position=(10.0, 20.0, 30.0), yaw=0.2, stamp=3.0, velocity=velocity,
                   acceleration=acceleration)


def test_guidance_moves_the_slot_with_the_leader_over_the_command_age() -> None:
    guidance = SlotGuidance((1.0, 0.0, 0.0), feedforward=True, max_extrapolation=1.0)
    out = guidance.update('tracking', command((2.0, 0.0, 0.0), (0.0, 4.0, 0.0)),
                          np.zeros(3), PERIOD, age=0.5)
    assert_allclose(out.reference, [11.0 + 1.0, 20.0 + 0.5, 30.0, 0.2])
    assert out.rates is not None
    assert_allclose(out.rates, [[2.0, 2.0, 0.0, 0.0], [0.0, 4.0, 0.0, 0.0]])
    held = guidance.update('holding', command((2.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
                           np.zeros(3), PERIOD, age=0.5)
    assert held.rates is None


def test_guidance_without_feedforward_holds_the_command_as_the_paper() -> None:
    guidance = SlotGuidance((1.0, 0.0, 0.0))
    out = guidance.update('tracking', command((2.0, 0.0, 0.0), (0.0, 4.0, 0.0)),
                          np.zeros(3), PERIOD, age=0.5)
    assert_allclose(out.reference, [11.0, 20.0, 30.0, 0.2])
    assert out.rates is None
