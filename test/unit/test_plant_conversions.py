"""Round trips through qf_plant_sim.conversions, read back by the agent's conversions."""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from numpy.testing import assert_allclose

import qf_model as dyn
from qf_agent import conversions as agent_cv
from qf_common.checks import all_finite
from qf_plant_sim import conversions as cv

STAMP = Time(sec=3, nanosec=500)


def flying_state() -> np.ndarray:
    state = np.zeros(dyn.N_STATES)
    state[[dyn.X, dyn.Y, dyn.Z]] = (12.0, -4.0, 20.0)
    state[[dyn.X_DOT, dyn.Y_DOT, dyn.Z_DOT]] = (1.5, -0.5, 0.2)
    state[[dyn.PSI, dyn.THETA, dyn.PHI]] = (0.7, -0.1, 0.15)
    state[[dyn.PSI_DOT, dyn.THETA_DOT, dyn.PHI_DOT]] = (0.05, 0.02, -0.03)
    return state


def test_odometry_round_trip_gives_back_the_state() -> None:
    state = flying_state()
    msg = cv.odometry_from_state(state, STAMP, 5)
    assert msg.header.frame_id == "world" and msg.child_frame_id == "quad5/base_link"
    assert (msg.pose.pose.position.x, msg.pose.pose.position.z) == (12.0, 20.0)
    assert_allclose(agent_cv.state_from_odometry(msg), state, atol=1e-12)


def test_odometry_message_to_state_and_back_keeps_the_message() -> None:
    first = cv.odometry_from_state(flying_state(), STAMP, 2)
    again = cv.odometry_from_state(agent_cv.state_from_odometry(first), STAMP, 2)
    for a, b in ((first.pose.pose.orientation, again.pose.pose.orientation),
                 (first.twist.twist.linear, again.twist.twist.linear),
                 (first.twist.twist.angular, again.twist.twist.angular)):
        assert_allclose([a.x, a.y, a.z], [b.x, b.y, b.z], atol=1e-12)


def test_twist_is_in_the_body_frame() -> None:
    state = np.zeros(dyn.N_STATES)
    state[dyn.X_DOT], state[dyn.PSI] = 2.0, np.pi / 2  # flying along world x, nose along y
    twist = cv.odometry_from_state(state, STAMP, 1).twist.twist.linear
    assert_allclose([twist.x, twist.y, twist.z], [0.0, -2.0, 0.0], atol=1e-12)


def test_control_round_trip_from_the_agent_to_the_plant() -> None:
    control = np.array([2.5, -0.2, 0.1, 0.3])
    assert_allclose(cv.control_from_message(agent_cv.control_message(control, STAMP, 1)), control)


def test_non_finite_control_passes_through_for_the_plant_to_refuse() -> None:
    msg = agent_cv.control_message(np.array([np.nan, 0.0, 0.0, 0.0]), STAMP, 1)
    assert not all_finite(cv.control_from_message(msg))
