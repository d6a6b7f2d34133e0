"""Bad input values are refused with a reason and counted; good ones pass."""

from __future__ import annotations

import math

import numpy as np
import pytest

import qf_model as dyn
from qf_agent.failover.source_selection import Command
from qf_agent.input_checks import (
    MAX_POSITION,
    Refusals,
    command_problem,
    neighbour_problem,
    position_problem,
    sender_problem,
    state_problem,
)


def command(position: tuple[float, float, float] = (0.0, 0.0, 10.0), yaw: float = 0.0,
            mission_time: float = 1.0) -> Command:
    return Command(station="formation1/ground_station", seq=1, phase="track",
                   mission_time=mission_time, position=position, yaw=yaw, stamp=1.0)


def test_a_plausible_state_command_and_position_pass() -> None:
    state = np.zeros(dyn.N_STATES)
    state[dyn.Z], state[dyn.X_DOT], state[dyn.PSI] = 10.0, 3.0, 3.0
    assert state_problem(state) is None
    assert command_problem(command(), 1, 1) is None
    assert position_problem([1.0, 2.0, 3.0]) is None
    assert sender_problem(2, {2, 3}, "relay") is None


@pytest.mark.parametrize("index, value, words", [
    (dyn.X, math.nan, "not finite"),
    (dyn.Z_DOT, math.inf, "not finite"),
    (dyn.Y, 2 * MAX_POSITION, "position"),
    (dyn.X_DOT, 1e4, "velocity"),
    (dyn.THETA, 50.0, "attitude"),
    (dyn.PHI_DOT, -1e3, "angular rate"),
])
def test_odometry_with_a_bad_value_is_refused(index: int, value: float, words: str) -> None:
    state = np.zeros(dyn.N_STATES)
    state[index] = value
    problem = state_problem(state)
    assert problem is not None and words in problem


def test_a_command_for_another_formation_is_refused() -> None:
    problem = command_problem(command(), 2, 1)
    assert problem is not None and "formation 2" in problem


@pytest.mark.parametrize("cmd, words", [
    (command(position=(1e9, 0.0, 10.0)), "beyond"),
    (command(yaw=100.0), "yaw"),
    (command(mission_time=-5.0), "mission time"),
])
def test_a_command_with_an_absurd_magnitude_is_refused(cmd: Command, words: str) -> None:
    problem = command_problem(cmd, 1, 1)
    assert problem is not None and words in problem


def test_a_non_finite_command_is_refused_by_its_conversion() -> None:
    with pytest.raises(ValueError, match="finite"):
        command(position=(math.nan, 0.0, 0.0))


def test_a_relay_from_an_agent_that_is_not_a_neighbour_is_refused() -> None:
    problem = sender_problem(9, {2, 3}, "relay")
    assert problem is not None and "quad9" in problem and "[2, 3]" in problem


def test_a_non_finite_or_absurd_relayer_position_is_refused() -> None:
    assert position_problem([math.nan, 0.0, 0.0]) is not None
    assert position_problem([0.0, -1e7, 0.0]) is not None


def test_refusals_are_counted_per_input_and_in_total() -> None:
    refusals = Refusals()
    assert refusals.count("odom") == 1
    assert refusals.count("odom") == 2
    assert refusals.count("uplink") == 1
    assert (refusals.of("odom"), refusals.of("relay"), refusals.total) == (2, 0, 3)


WATCHED = ("/formation1/quad2", "/formation1/quad3")


def test_a_watched_neighbours_status_passes() -> None:
    assert neighbour_problem(2, 1, [1.0, 2.0, 3.0], 1, WATCHED) is None


@pytest.mark.parametrize("agent, formation, position, words", [
    (2, 2, [0.0, 0.0, 1.0], "formation 2"),  # another formation's quadcopter
    (7, 1, [0.0, 0.0, 1.0], "quad7"),  # a quadcopter it does not watch
    (1, 1, [0.0, 0.0, 1.0], "quad1"),  # itself
    (2, 1, [math.inf, 0.0, 1.0], "not finite"),
    (3, 1, [0.0, -2 * MAX_POSITION, 1.0], "beyond"),
])
def test_a_bad_neighbour_status_is_refused(agent: int, formation: int, position: list[float],
                                           words: str) -> None:
    problem = neighbour_problem(agent, formation, position, 1, WATCHED)
    assert problem is not None and words in problem
