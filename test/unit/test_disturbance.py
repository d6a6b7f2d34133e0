"""Disturbances of the plant: Dryden gusts, drag, odometry noise, and the integral action.

The wind-offset claim runs the LQR PI law of both schemes at 100 Hz against the
NONLINEAR plant (``PlantSimulator``, RK4 at 2 ms) in a steady wind.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest
import yaml
from numpy.testing import assert_array_equal

import qf_model as dyn
from qf_agent.control.lqr_pi import make_controller
from qf_mission import MissionError, parse_mission
from qf_plant_sim.disturbance import (
    DisturbanceConfig,
    DisturbanceError,
    Disturbances,
    dryden_parameters,
)
from qf_plant_sim.simulator import PlantSimulator

PERIOD = 0.01  # s
WIND = (4.0, -2.0, 0.0)  # m/s, steady
OFFSET_TOLERANCE = 0.02  # [m] steady-state offset under steady wind, integral action on


def test_dryden_scales_follow_mil_f_8785c_at_low_altitude() -> None:
    sigma, length = dryden_parameters(15.4, 50 * 0.3048)  # moderate, h = 50 ft
    factor = 0.177 + 0.000823 * 50
    assert sigma[2] == pytest.approx(1.54)
    assert sigma[0] == pytest.approx(1.54 / factor ** 0.4)
    assert length[2] == pytest.approx(50 * 0.3048)
    assert length[0] == pytest.approx(50 / factor ** 1.2 * 0.3048)


def test_gusts_have_the_standard_deviation_of_the_model_and_no_mean() -> None:
    config = DisturbanceConfig(wind=(5.0, 0.0, 0.0), gust_intensity=15.4, turbulence_altitude=10.0,
                               seed=3)
    disturbances = Disturbances(config, 0.05)  # 3000 s: some 200 correlation times of u
    samples = np.array([disturbances.wind() for _ in range(60_000)]) - config.wind
    sigma, _ = dryden_parameters(15.4, 10.0)
    assert np.std(samples, axis=0) == pytest.approx(sigma, rel=0.15)
    assert np.all(np.abs(np.mean(samples, axis=0)) < 0.25 * sigma)


def test_gusts_and_noise_are_deterministic_per_seed_and_plant() -> None:
    config = DisturbanceConfig(gust_intensity=7.7, noise_position=0.05, seed=11)
    state = dyn.hover_state((1.0, 2.0, 3.0))

    def draw(stream: int) -> np.ndarray:
        d = Disturbances(config, PERIOD, stream)
        return np.array([np.concatenate([d.wind(), d.measured(state)]) for _ in range(50)])

    assert_array_equal(draw(1), draw(1))
    assert not np.array_equal(draw(1), draw(2))


def test_calm_air_is_the_papers_plant() -> None:
    disturbances = Disturbances(DisturbanceConfig(), PERIOD)
    assert disturbances.drag_coefficient == 0.0
    state = dyn.hover_state((1.0, 2.0, 3.0))
    assert disturbances.measured(state) is state


def test_bad_options_are_refused_by_name() -> None:
    with pytest.raises(DisturbanceError, match='gust_intensity'):
        DisturbanceConfig(gust_intensity=-1.0)
    with pytest.raises(DisturbanceError, match='drag_coefficient'):
        DisturbanceConfig(drag_coefficient=0.0)


def test_drag_takes_an_uncontrolled_vehicle_to_the_wind_speed() -> None:
    params = dyn.QuadcopterParameters(mass=2.0)
    simulator = PlantSimulator(params, dyn.hover_state((0.0, 0.0, 50.0)), model='nonlinear')
    for _ in range(round(60.0 / PERIOD)):  # τ = m / c_d = 4 s
        simulator.advance(np.zeros(4), PERIOD, WIND, 0.5)
    state = simulator.state
    assert state[[dyn.X_DOT, dyn.Y_DOT]] == pytest.approx(WIND[:2], abs=1e-3)


@cache
def hover_in_wind(scheme: str) -> tuple[float, float]:
    """(largest, final) horizontal offset [m] of a vehicle holding a point in steady wind."""
    params = dyn.QuadcopterParameters(mass=2.0 if scheme == 'servo' else 3.0)
    controller = make_controller(scheme, dyn.linear_model(params), period=PERIOD,
                                 limits=dyn.control_bounds(params),
                                 feedforward=dyn.reference_state_matrices(params))
    start = dyn.hover_state((0.0, 0.0, 20.0))
    simulator = PlantSimulator(params, start, model='nonlinear')
    r = np.array([0.0, 0.0, 20.0, 0.0])
    offsets = []
    for _ in range(round(40.0 / PERIOD)):
        upsilon = controller.update(simulator.state, r)
        simulator.advance(upsilon, PERIOD, WIND, 0.5)
        offsets.append(float(np.linalg.norm(simulator.state[[dyn.X, dyn.Y]])))
    return max(offsets), float(np.mean(offsets[-round(5.0 / PERIOD):]))


@pytest.mark.parametrize('scheme', ['servo', 'model_following'])
def test_integral_action_removes_the_steady_wind_offset(scheme: str) -> None:
    largest, final = hover_in_wind(scheme)
    assert largest > 0.2  # the wind (2.2 N of drag) does push the vehicle off
    assert final < OFFSET_TOLERANCE, f'{scheme}: {final:.4f} m left after 35 s'


def _mission_with(**top: object) -> dict[str, object]:
    data: dict[str, object] = yaml.safe_load(
        (Path(__file__).parents[2] / 'missions' / 'test_feedforward.yaml').read_text())
    data.update(top)
    return data


def test_a_mission_disturbance_reaches_every_plant_as_parameters() -> None:
    mission = parse_mission(_mission_with(disturbance={
        'wind': [3, 0, 0], 'gust_intensity': 7.7, 'odometry_noise': {'position': 0.02},
        'seed': 5}), source='test')
    assert mission.disturbance is not None
    parameters = mission.disturbance.parameters()
    assert parameters['wind'] == [3.0, 0.0, 0.0] and parameters['disturbance_seed'] == 5
    assert parameters['noise_position'] == 0.02 and parameters['noise_velocity'] == 0.0
    assert parse_mission(_mission_with(), source='test').disturbance is None


@pytest.mark.parametrize(('block', 'message'), [
    ({'wind': [3, 0]}, r'disturbance\.wind: expected 3 finite numbers'),
    ({'gust_intensity': -1}, r'disturbance\.gust_intensity: expected a finite number >= 0'),
    ({'gusts': 1}, r"disturbance.*unknown key 'gusts'"),
    ({'seed': 1.5}, r'disturbance\.seed: expected an integer'),
])
def test_a_bad_disturbance_is_refused_naming_the_field(block: dict[str, object],
                                                        message: str) -> None:
    with pytest.raises(MissionError, match=message):
        parse_mission(_mission_with(disturbance=block), source='test')


def test_feedforward_must_be_a_boolean() -> None:
    data = _mission_with()
    data['formations'][0]['feedforward'] = 'yes'  # type: ignore[index]
    with pytest.raises(MissionError,
                       match=r'formations\[0\]\.feedforward: expected true or false'):
        parse_mission(data, source='test')
