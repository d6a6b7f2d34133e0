"""Behaviour of the LQR PI design and controller (eqs. 6-20), both schemes.

Closed-loop figures come from the controller at 100 Hz against the NONLINEAR
plant (``PlantSimulator``, RK4 at 2 ms).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import control  # type: ignore[import-untyped]
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import qf_model as dyn
from qf_agent.control.lqr_pi import (
    DEFAULT_Q_INTEGRAL,
    DEFAULT_Q_PLANT,
    DEFAULT_R_CONTROL,
    DEFAULT_REFERENCE_POLES,
    ControlDesignError,
    ControllerInputError,
    LqrPiController,
    ReferenceModelError,
    augmented_system,
    check_design,
    check_servo_rank_condition,
    design_lqr_pi,
    make_controller,
)
from qf_agent.control.reference_model import ReferenceModel
from qf_plant_sim.simulator import PlantSimulator

MASSES = (2.0, 3.0)  # kg, formations 1 and 2
SCHEMES = ('servo', 'model_following')
CONTROL_PERIOD = 0.01  # s, 100 Hz


def plant(mass: float) -> dyn.StateSpaceMatrices:
    return dyn.linear_model(dyn.QuadcopterParameters(mass=mass))


def design(scheme: str, mass: float, **weights: object) -> LqrPiController:
    return make_controller(scheme, plant(mass), period=CONTROL_PERIOD,
                           **weights)  # type: ignore[arg-type]


def hover_at(position: tuple[float, float, float], psi: float = 0.0) -> np.ndarray:
    state = np.zeros(dyn.N_STATES)
    state[[dyn.X, dyn.Y, dyn.Z, dyn.PSI]] = (*position, psi)
    return state


@dataclass(frozen=True)
class Run:
    time: np.ndarray      # s
    outputs: np.ndarray   # y_q − y_q(0), (N, 4) [m, m, m, rad]
    controls: np.ndarray  # Υ, (N, 4)
    states: np.ndarray    # x_q, (N, 12)
    controller: LqrPiController

    def effort(self) -> float:
        """∫ ‖Υ‖² dt with Υ held over each control period."""
        return float(np.sum(self.controls**2) * CONTROL_PERIOD)


@cache
def closed_loop(scheme: str, mass: float, step: tuple[float, float, float, float],
                duration: float = 20.0) -> Run:
    """Hover at (0, 0, 20 m), bumpless start, then command ``step`` relative to it."""
    params = dyn.QuadcopterParameters(mass=mass)
    start = hover_at((0.0, 0.0, 20.0))
    simulator = PlantSimulator(params, start, model='nonlinear')
    controller = make_controller(scheme, dyn.linear_model(params), period=CONTROL_PERIOD)
    controller.reset(simulator.state)
    command = dyn.linear_model(params).C @ start + np.array(step)
    times, outputs, controls, states = [], [], [], []
    for _ in range(round(duration / CONTROL_PERIOD)):
        state = simulator.state
        upsilon = controller.update(state, command)
        times.append(simulator.time)
        outputs.append((state - start)[[dyn.X, dyn.Y, dyn.Z, dyn.PSI]])
        controls.append(upsilon)
        states.append(state)
        simulator.advance(upsilon, CONTROL_PERIOD)
    return Run(np.array(times), np.array(outputs), np.array(controls), np.array(states),
               controller)


# -- design ---------------------------------------------------------------------------

def test_augmented_system_has_the_block_structure_of_eq_11() -> None:
    a_q, b_q, c_q, d_q = plant(3.0)
    model = ReferenceModel.from_poles((-1.0, -1.0), 4)
    a_tilde, b_tilde = augmented_system((a_q, b_q, c_q, d_q), model)
    assert a_tilde.shape == (24, 24)
    assert b_tilde.shape == (24, 4)
    assert_array_equal(a_tilde[:4, :4], np.zeros((4, 4)))
    assert_array_equal(a_tilde[:4, 4:16], c_q)
    assert_array_equal(a_tilde[:4, 16:], -model.C_r)
    assert_array_equal(a_tilde[4:16, 4:16], a_q)
    assert_array_equal(a_tilde[16:, 16:], model.A_r)
    assert_array_equal(a_tilde[4:16, 16:], np.zeros((12, 8)))
    assert_array_equal(b_tilde, np.vstack([d_q, b_q, np.zeros((8, 4))]))


@pytest.mark.parametrize('mass', MASSES)
@pytest.mark.parametrize('scheme', SCHEMES)
def test_closed_loop_of_the_augmented_system_is_stable(scheme: str, mass: float) -> None:
    gains = design(scheme, mass).gains
    eigenvalues = np.linalg.eigvals(gains.A_tilde - gains.B_tilde @ gains.K)
    assert np.all(eigenvalues.real < -0.1), eigenvalues
    assert_allclose(np.sort_complex(eigenvalues), np.sort_complex(gains.closed_loop_eigenvalues),
                    atol=1e-8)


@pytest.mark.parametrize('scheme', SCHEMES)
def test_gain_solves_the_riccati_equation_and_splits_as_eq_17(scheme: str) -> None:
    gains = design(scheme, 2.0).gains
    a, b, p, q, r = gains.A_tilde, gains.B_tilde, gains.P, gains.Q, gains.R
    residual = a.T @ p + p @ a + q - p @ b @ np.linalg.solve(r, b.T) @ p
    assert np.max(np.abs(residual)) < 1e-8 * max(1.0, np.max(np.abs(p)))
    assert_allclose(gains.K, np.linalg.solve(r, b.T @ p), atol=1e-8)
    n_r = 0 if scheme == 'servo' else 8
    assert gains.K_I.shape == (4, 4)
    assert gains.K_xq.shape == (4, 12)
    assert gains.K_xr.shape == (4, n_r)
    assert_array_equal(np.hstack([gains.K_I, gains.K_xq, gains.K_xr]), gains.K)



@pytest.mark.parametrize('scheme', SCHEMES)
@pytest.mark.parametrize('mass', MASSES)
def test_the_design_gives_python_controls_lqr_gain_and_eigenvalues(scheme: str,
                                                                  mass: float) -> None:
    """The agent solves the ARE with scipy; python-control (test-only) is the reference."""
    gains = design(scheme, mass).gains
    k, p, eigenvalues = control.lqr(gains.A_tilde, gains.B_tilde, gains.Q, gains.R)
    assert_allclose(gains.K, k, rtol=1e-7, atol=1e-9)
    assert_allclose(gains.P, p, rtol=1e-7, atol=1e-9)
    assert_allclose(np.sort_complex(gains.closed_loop_eigenvalues),
                    np.sort_complex(np.asarray(eigenvalues, dtype=complex)), rtol=1e-7)


@pytest.mark.parametrize('pair', [(-0.8, -0.8), (-1.0, -3.0), (-0.5 + 2j, -0.5 - 2j)])
def test_the_reference_model_places_the_poles_as_ackermanns_formula(
        pair: tuple[complex, complex]) -> None:
    model = ReferenceModel.from_poles(pair, 1)
    a = np.array([[0.0, 1.0], [0.0, 0.0]])
    b = np.array([[0.0], [1.0]])
    k = np.real(np.asarray(control.acker(a, b, pair))).reshape(1, 2)
    assert_allclose(model.A_r, a - b @ k, atol=1e-12)
    assert_allclose(np.sort_complex(np.linalg.eigvals(model.A_r)), np.sort_complex(pair),
                    atol=1e-6)


def test_servo_is_the_model_following_design_with_a_passthrough_reference_model() -> None:
    by_factory = design('servo', 2.0).gains
    by_hand = design_lqr_pi(plant(2.0), ReferenceModel.passthrough(4), DEFAULT_Q_INTEGRAL,
                            DEFAULT_Q_PLANT, [], DEFAULT_R_CONTROL)
    assert by_factory.scheme == 'servo'
    assert_allclose(by_factory.K, by_hand.K, atol=1e-12)


@pytest.mark.parametrize('mass', MASSES)
def test_both_schemes_share_feedback_gains_and_model_following_adds_k_xr(mass: float) -> None:
    servo = design('servo', mass).gains
    following = design('model_following', mass).gains
    assert_allclose(following.K_I, servo.K_I, atol=1e-7)
    assert_allclose(following.K_xq, servo.K_xq, atol=1e-7)
    assert np.max(np.abs(following.K_xr)) > 0.1


@pytest.mark.parametrize('mass', MASSES)
def test_default_reference_model_is_slower_than_the_servo_closed_loop(mass: float) -> None:
    servo = design('servo', mass).gains
    reference = ReferenceModel.from_poles(DEFAULT_REFERENCE_POLES, 4)
    assert np.max(servo.closed_loop_eigenvalues.real) < np.min(reference.eigenvalues.real) - 0.2


def test_reference_weights_do_not_change_the_gain_because_x_r_is_uncontrollable() -> None:
    without = design('model_following', 3.0, q_reference=0.0).gains
    weighted = design('model_following', 3.0, q_reference=np.linspace(0.5, 4.0, 8)).gains
    assert_allclose(weighted.K, without.K, atol=1e-7)


def test_paper_rank_condition_is_sixteen_with_x_y_z_psi_tracked() -> None:
    assert check_servo_rank_condition(*plant(2.0)) == 16
    report, _, _ = check_design(plant(2.0), ReferenceModel.passthrough(4), DEFAULT_Q_INTEGRAL,
                                DEFAULT_Q_PLANT, 0.0, DEFAULT_R_CONTROL)
    assert (report.controllability_rank, report.servo_rank) == (12, 16)
    assert 'rank 16' in report.summary()


def test_design_summary_is_one_line_naming_the_reference_eigenvalues() -> None:
    summary = design('model_following', 3.0).gains.report.summary()
    assert '\n' not in summary
    assert 'eigenvalues [-0.8' in summary and 'rank 16' in summary


def test_tracking_only_x_y_z_fails_the_rank_condition() -> None:
    a_q, b_q, c_q, _ = plant(2.0)
    with pytest.raises(ControlDesignError, match=r'eq\. 20.* = 15 but n_q \+ m_q = 16'):
        check_servo_rank_condition(a_q, b_q, c_q[:3], np.zeros((3, 4)))


def test_design_refuses_a_rank_deficient_servo_condition() -> None:
    a_q, b_q, _, d_q = plant(2.0)
    c_velocity = np.zeros((4, 12))  # tracks [x, y, z, ẋ]: ẋ has a zero at s = 0
    c_velocity[[0, 1, 2, 3], [dyn.X, dyn.Y, dyn.Z, dyn.X_DOT]] = 1.0
    with pytest.raises(ControlDesignError, match=r'rank condition \(eq\. 20\) fails.*= 15'):
        make_controller('servo', (a_q, b_q, c_velocity, d_q))


def test_design_refuses_an_uncontrollable_plant() -> None:
    a_q, b_q, c_q, d_q = plant(2.0)
    no_yaw = b_q.copy()
    no_yaw[:, dyn.TAU_PSI] = 0.0
    with pytest.raises(ControlDesignError, match='not controllable.*rank 10 but n_q = 12'):
        make_controller('model_following', (a_q, no_yaw, c_q, d_q))


def test_design_refuses_a_reference_model_that_is_not_hurwitz() -> None:
    with pytest.raises(ControlDesignError, match='Hurwitz'):
        make_controller('model_following', plant(3.0), reference_poles=(0.2, -1.0))


def test_design_refuses_a_reference_model_with_the_wrong_output_count() -> None:
    with pytest.raises(ReferenceModelError, match='expected 4 outputs but found 3'):
        design_lqr_pi(plant(3.0), ReferenceModel.from_poles((-1.0, -1.0), 3), DEFAULT_Q_INTEGRAL,
                      DEFAULT_Q_PLANT, 0.0, DEFAULT_R_CONTROL)


@pytest.mark.parametrize(('weights', 'message'), [
    ({'q_plant': [1.0] * 11 + [-1.0]}, 'Q must be positive semidefinite.*q_plant.*-1.0'),
    ({'q_integral': [1.0, np.nan, 1.0, 1.0]}, 'Q must be positive semidefinite.*q_integral'),
    ({'q_reference': -0.5}, 'Q must be positive semidefinite.*q_reference'),
    ({'r_control': [0.1, 1.0, 0.0, 1.0]}, 'R must be positive definite.*r_control'),
    ({'r_control': [0.1, -1.0, 1.0, 1.0]}, 'R must be positive definite'),
    ({'r_control': [0.1, 1.0, 1.0, np.inf]}, 'R must be positive definite'),
    ({'q_plant': [1.0] * 11}, 'q_plant: expected 12 weights but found 11'),
    ({'q_integral': [1.0] * 3}, 'q_integral: expected 4 weights but found 3'),
    ({'r_control': [1.0] * 5}, 'r_control: expected 4 weights but found 5'),
    ({'q_reference': [1.0] * 4}, 'q_reference: expected 8 weights but found 4'),
])
def test_design_refuses_bad_weights(weights: dict[str, object], message: str) -> None:
    with pytest.raises(ControlDesignError, match=message):
        design('model_following', 2.0, **weights)


def test_unknown_scheme_is_refused_listing_the_known_ones() -> None:
    with pytest.raises(ControlDesignError, match='known schemes: servo, model_following'):
        make_controller('pid', plant(2.0))


# -- controller -----------------------------------------------------------------------

@pytest.mark.parametrize('scheme', SCHEMES)
def test_bumpless_reset_gives_zero_control_at_the_start_state(scheme: str) -> None:
    controller = design(scheme, 3.0)
    start = hover_at((12.0, -7.0, 30.0), psi=0.4)
    controller.reset(start)
    assert_allclose(controller.control(start), np.zeros(4), atol=1e-9)
    assert_allclose(controller.tracking_error, np.zeros(4), atol=1e-12)
    # even when the first command jumps, the first Υ is zero: no kick
    upsilon = controller.update(start, [20.0, -7.0, 35.0, 0.4])
    assert_allclose(upsilon, np.zeros(4), atol=1e-9)


def test_first_update_resets_an_uninitialised_controller_bumplessly() -> None:
    controller = design('model_following', 2.0)
    start = hover_at((50.0, 20.0, 15.0))
    assert not controller.initialised
    tracked = start[[dyn.X, dyn.Y, dyn.Z, dyn.PSI]]
    assert_allclose(controller.update(start, tracked), np.zeros(4), atol=1e-9)
    assert controller.initialised


@pytest.mark.parametrize('scheme', SCHEMES)
def test_controller_refuses_non_finite_state_and_command(scheme: str) -> None:
    controller = design(scheme, 2.0)
    state = hover_at((0.0, 0.0, 10.0))
    controller.reset(state)
    bad_state = state.copy()
    bad_state[dyn.THETA] = np.nan
    with pytest.raises(ControllerInputError, match='x_q must be finite'):
        controller.update(bad_state, np.zeros(4))
    with pytest.raises(ControllerInputError, match='r must be finite'):
        controller.update(state, [0.0, np.inf, 0.0, 0.0])
    with pytest.raises(ControllerInputError, match=r'r: expected shape \(4,\) but found \(3,\)'):
        controller.update(state, np.zeros(3))


def test_each_update_integrates_the_tracking_error_over_one_fixed_period() -> None:
    controller = make_controller('servo', plant(2.0), period=0.02)
    start = hover_at((0.0, 0.0, 10.0))
    controller.reset(start)
    before = controller.integrated_error
    command = np.array([1.0, -2.0, 13.0, 0.5])
    controller.update(start, command)
    # servo: y_r = r, so e_y grows by (y_q − r) T with T = 0.02 s
    assert controller.period == 0.02
    assert_allclose(controller.integrated_error - before,
                    (start[[dyn.X, dyn.Y, dyn.Z, dyn.PSI]] - command) * 0.02, atol=1e-12)


def test_a_late_update_advances_the_law_by_the_whole_periods_that_went_by() -> None:
    controller = make_controller('model_following', plant(3.0), period=0.01)
    start = hover_at((0.0, 0.0, 10.0))
    controller.reset(start)
    x_r, before = controller.reference_state, controller.integrated_error
    command = np.array([5.0, 0.0, 12.0, 0.0])
    y_r_start = controller.gains.reference_model.output(x_r, command)
    controller.update(start, command, periods=3)
    x_expected, y_r_integral = controller.gains.reference_model.advance(x_r, command, 0.03)
    assert_allclose(controller.reference_state, x_expected, atol=1e-12)
    assert_allclose(controller.integrated_error - before,
                    start[[dyn.X, dyn.Y, dyn.Z, dyn.PSI]] * 0.03 - y_r_integral, atol=1e-12)
    assert_allclose(controller.reference_output, y_r_start, atol=1e-12)
    with pytest.raises(ControllerInputError, match='periods must be >= 1'):
        controller.update(start, command, periods=0)


@pytest.mark.parametrize('scheme', SCHEMES)
def test_a_retimed_law_holds_its_new_period_as_the_old_law_holds_whole_periods(
        scheme: str) -> None:
    params = dyn.QuadcopterParameters(mass=3.0)
    retimed, late = (make_controller(scheme, dyn.linear_model(params), period=0.01,
                                     feedforward=dyn.reference_state_matrices(params))
                     for _ in range(2))
    start, command = hover_at((1.0, 2.0, 10.0)), np.array([5.0, -1.0, 12.0, 0.3])
    rates = np.array([[1.0, 0.0, 0.5, 0.0], [0.1, 0.0, 0.0, 0.0]])
    for law in (retimed, late):
        law.reset(start)
        law.update(start, command, rates=rates)  # the state (e_y, x_r) moves off its start
    retimed.retime(0.03)
    assert retimed.period == 0.03
    assert_allclose(retimed.integrated_error, late.integrated_error, atol=0)  # no bump
    for _ in range(3):
        assert_allclose(retimed.update(start, command, rates=rates),
                        late.update(start, command, periods=3, rates=rates), atol=1e-12)
        assert_allclose(retimed.integrated_error, late.integrated_error, atol=1e-12)
        assert_allclose(retimed.reference_state, late.reference_state, atol=1e-12)
    assert_allclose(retimed.sampled_law(0.01), late.sampled_law(0.01), atol=0)


STEPS = ((10.0, -10.0, 5.0, 1.0), (-10.0, 10.0, -5.0, -1.0))  # [m, m, m, rad]


@pytest.mark.parametrize('step', STEPS)
@pytest.mark.parametrize('mass', MASSES)
@pytest.mark.parametrize('scheme', SCHEMES)
def test_steps_in_all_four_outputs_are_tracked_with_zero_steady_state_error(
        scheme: str, mass: float, step: tuple[float, ...]) -> None:
    run = closed_loop(scheme, mass, step)
    assert_allclose(run.outputs[-1], step, rtol=0.0, atol=1e-3)  # m, m, m, rad
    assert_allclose(run.controller.tracking_error, np.zeros(4), atol=1e-3)
    assert_allclose(run.states[-1][[dyn.X_DOT, dyn.Y_DOT, dyn.Z_DOT, dyn.THETA, dyn.PHI]],
                    np.zeros(5), atol=1e-3)
    # 10 m horizontal and 5 m vertical at once, without leaving the actuator range
    assert np.max(np.abs(run.states[:, [dyn.THETA, dyn.PHI]])) < 0.5  # rad
    thrust = run.controls[:, dyn.THRUST] + mass * 9.81
    assert thrust.min() > 0.0 and thrust.max() < 2.5 * mass * 9.81
    assert np.max(np.abs(run.controls[:, 1:])) < 20.0  # rad/s²


@pytest.mark.parametrize('mass', MASSES)
def test_model_following_is_smoother_and_cheaper_and_servo_is_faster(mass: float) -> None:
    """The paper's Section 4.1 result on a 5 m step in x."""
    servo = closed_loop('servo', mass, (5.0, 0.0, 0.0, 0.0))
    following = closed_loop('model_following', mass, (5.0, 0.0, 0.0, 0.0))
    servo_info = control.step_info(servo.outputs[:, 0], servo.time, yfinal=5.0)
    following_info = control.step_info(following.outputs[:, 0], following.time, yfinal=5.0)
    assert following_info['Overshoot'] < 1.0  # percent
    assert following.effort() < servo.effort()
    assert servo_info['RiseTime'] < following_info['RiseTime']  # 10-90 %
    assert servo_info['SettlingTime'] < following_info['SettlingTime']  # 2 %


# -- actuator limits and anti-windup ------------------------------------------------

def guarded_run(scheme: str, mass: float, step: tuple[float, float, float, float], *,
                guard: bool, duration: float = 40.0,
                starved: tuple[int, int, int] | None = None) -> Run:
    """Hover at (0, 0, 20 m), then ``step``; with ``guard`` the law knows the limits.

    ``starved = (first, count, periods)``: from control period ``first`` on, ``count``
    periods go by in updates of ``periods`` each (a late loop, Υ held meanwhile).
    """
    params = dyn.QuadcopterParameters(mass=mass)
    start = hover_at((0.0, 0.0, 20.0))
    simulator = PlantSimulator(params, start, model='nonlinear')
    controller = make_controller(scheme, dyn.linear_model(params), period=CONTROL_PERIOD,
                                 limits=dyn.control_bounds(params) if guard else None)
    controller.reset(simulator.state)
    command = dyn.linear_model(params).C @ start + np.array(step)
    times, outputs, controls, states = [], [], [], []
    done = 0
    while done < round(duration / CONTROL_PERIOD):
        periods = 1
        if starved is not None and starved[0] <= done < starved[0] + starved[1]:
            periods = starved[2]
        state = simulator.state
        upsilon = controller.update(state, command, periods)
        times.append(simulator.time)
        outputs.append((state - start)[[dyn.X, dyn.Y, dyn.Z, dyn.PSI]])
        controls.append(upsilon)
        states.append(state)
        simulator.advance(upsilon, periods * CONTROL_PERIOD)
        done += periods
    return Run(np.array(times), np.array(outputs), np.array(controls), np.array(states),
               controller)


def overshoot(run: Run, axis: int, step: float) -> float:
    """Largest excursion past the commanded step along output ``axis`` [m]."""
    return float(np.max(run.outputs[:, axis] * np.sign(step)) - abs(step))


def within_limits(run: Run, mass: float) -> bool:
    lower, upper = dyn.control_bounds(dyn.QuadcopterParameters(mass=mass))
    return bool(np.all(run.controls >= lower) and np.all(run.controls <= upper))


def test_control_bounds_are_the_limits_the_plant_applies() -> None:
    params = dyn.QuadcopterParameters(mass=2.0)
    lower, upper = dyn.control_bounds(params)
    wild = np.array([[1e3, -1e3, 1e3, -1e3], [-1e3, 1e3, -1e3, 1e3], [1.0, 2.0, -3.0, 4.0]])
    for control_vector in wild:
        assert_array_equal(np.clip(control_vector, lower, upper),
                           dyn.saturate_control(control_vector, params))


@pytest.mark.parametrize('mass', MASSES)
def test_a_60_m_climb_stays_within_the_limits_and_does_not_wind_up(mass: float) -> None:
    step = (0.0, 0.0, 60.0, 0.0)
    guarded = guarded_run('servo', mass, step, guard=True)
    unguarded = guarded_run('servo', mass, step, guard=False)
    assert within_limits(guarded, mass)
    assert guarded.controller.saturated.shape == (4,)
    # measured: 12.2 m (2 kg) and 9.6 m (3 kg) guarded; the unguarded law overshoots
    # by 183 m / 156 m, falls back and hits the ground
    assert overshoot(guarded, 2, 60.0) < 15.0
    assert overshoot(unguarded, 2, 60.0) > 100.0
    assert_allclose(guarded.outputs[-1], step, atol=1e-2)
    assert unguarded.states[:, dyn.Z].min() < 1.0  # the unguarded one crashed


@pytest.mark.parametrize('mass', MASSES)
def test_a_40_m_step_in_x_saturating_the_pitch_torque_overshoots_less_guarded(
        mass: float) -> None:
    step = (40.0, 0.0, 0.0, 0.0)
    guarded = guarded_run('servo', mass, step, guard=True)
    unguarded = guarded_run('servo', mass, step, guard=False)
    assert within_limits(guarded, mass)
    assert not within_limits(unguarded, mass)  # the paper's law asks for more than 20 rad/s²
    # measured: 0.66 m / 0.80 m guarded against 1.35 m / 1.26 m unguarded
    assert overshoot(guarded, 0, 40.0) < 1.0
    assert overshoot(unguarded, 0, 40.0) > 1.2
    assert_allclose(guarded.outputs[-1], step, atol=1e-2)


@pytest.mark.parametrize('scheme', SCHEMES)
def test_a_step_inside_the_limits_is_identical_with_and_without_the_guard(scheme: str) -> None:
    step = (5.0, -5.0, 3.0, 0.5)
    guarded = guarded_run(scheme, 2.0, step, guard=True, duration=10.0)
    unguarded = guarded_run(scheme, 2.0, step, guard=False, duration=10.0)
    assert within_limits(unguarded, 2.0)
    assert_array_equal(guarded.controls, unguarded.controls)
    assert_array_equal(guarded.states, unguarded.states)
    assert not guarded.controller.saturated.any()


@pytest.mark.parametrize('mass', MASSES)
def test_a_starved_loop_during_a_saturated_climb_does_not_diverge(mass: float) -> None:
    """3 s of 100 ms gaps (10 periods per update) from 1 s into a 60 m climb."""
    step = (0.0, 0.0, 60.0, 0.0)
    starved = (100, 300, 10)
    guarded = guarded_run('servo', mass, step, guard=True, duration=60.0, starved=starved)
    unguarded = guarded_run('servo', mass, step, guard=False, duration=60.0, starved=starved)
    assert within_limits(guarded, mass)
    assert overshoot(guarded, 2, 60.0) < 15.0  # measured 9.1 m (2 kg), 10.4 m (3 kg)
    assert_allclose(guarded.outputs[-1], step, atol=1e-2)
    assert np.ptp(guarded.outputs[-500:, 2]) < 1e-2  # settled over the last 5 s
    assert overshoot(unguarded, 2, 60.0) > 100.0


def test_limits_must_be_ordered_and_of_the_control_size() -> None:
    gains = design('servo', 2.0).gains
    with pytest.raises(ControllerInputError, match='expected lower < upper'):
        LqrPiController(gains, CONTROL_PERIOD, (np.ones(4), np.zeros(4)))
    with pytest.raises(ControllerInputError, match=r'expected shape \(4,\)'):
        LqrPiController(gains, CONTROL_PERIOD, (np.zeros(3), np.ones(3)))
