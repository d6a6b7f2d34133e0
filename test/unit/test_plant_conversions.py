"""Round trips through qf_plant_sim.conversions, read back by the agent's conversions."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from cdr_reference import zero_padding
from numpy.testing import assert_allclose
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

import qf_model as dyn
from qf_agent import conversions as agent_cv
from qf_core.checks import all_finite
from qf_core.stamps import nanoseconds, time_of
from qf_plant_sim import conversions as cv
from qf_plant_sim.settings import PlantSettings
from qf_ros.cdr import CdrError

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


def random_states(count: int, seed: int) -> np.ndarray:
    """States x_q of every sign and scale; pitch inside ±1.5 rad (no gimbal lock)."""
    rng = np.random.default_rng(seed)
    states = rng.uniform(-1.0, 1.0, (count, dyn.N_STATES)) * 10.0 ** rng.integers(
        -3, 4, (count, dyn.N_STATES))
    states[:, [dyn.PSI, dyn.PHI]] = rng.uniform(-np.pi, np.pi, (count, 2))
    states[:, dyn.THETA] = rng.uniform(-1.5, 1.5, count)
    return states


def test_odometry_writer_gives_the_bytes_of_odometry_from_state() -> None:
    for agent in (1, 5, 10, 123):
        writer = cv.OdometryWriter(agent)
        for k, state in enumerate(random_states(300, agent)):
            stamp = k * 10_000_000 + agent * 7
            expected = serialize_message(cv.odometry_from_state(state, time_of(stamp), agent))
            assert writer.encode(state, stamp) == zero_padding(expected, 2)


def test_odometry_writer_passes_a_non_finite_state_through_as_odometry_from_state() -> None:
    state = flying_state()
    state[dyn.Y], state[dyn.PSI_DOT] = np.nan, np.inf
    expected = serialize_message(cv.odometry_from_state(state, STAMP, 3))
    assert cv.OdometryWriter(3).encode(state, nanoseconds(STAMP)) == zero_padding(expected, 2)


def test_control_from_bytes_reads_what_control_from_message_reads() -> None:
    rng = np.random.default_rng(4)
    for agent in (1, 10):
        for k in range(100):
            msg = agent_cv.control_message(rng.normal(0.0, 5.0, 4), time_of(k * 3_333_333), agent)
            control, frame_id, stamp_ns = cv.control_from_bytes(serialize_message(msg))
            assert control.tobytes() == cv.control_from_message(msg).tobytes()
            assert (frame_id, stamp_ns) == (msg.header.frame_id, k * 3_333_333)


def test_control_from_bytes_passes_nan_through_and_refuses_bad_bytes() -> None:
    buf = serialize_message(agent_cv.control_message(np.array([np.nan, 0.0, 0.0, 0.0]), STAMP, 1))
    assert not all_finite(cv.control_from_bytes(buf)[0])
    with pytest.raises(CdrError, match="control: 67 bytes end before the control"):
        cv.control_from_bytes(buf[:-1])


def test_a_lockstep_step_ends_at_its_clock() -> None:
    end = time_of(2_010_000_000)
    assert cv.step_end(Clock(clock=end)) == end


def test_the_initial_state_is_at_rest_on_the_initial_position_and_yaw() -> None:
    settings = PlantSettings(agent=4, initial_position=(1.0, -2.0, 0.5), initial_yaw=0.3)
    assert_allclose(settings.initial_state(), dyn.hover_state((1.0, -2.0, 0.5), 0.3))
    for position in ((1.0, 2.0), (0.0, float("nan"), 0.0)):
        with pytest.raises(ValueError, match="plant quad4: initial_position: expected 3 finite"):
            PlantSettings(agent=4, initial_position=position).initial_state()


def test_the_plant_summary_names_model_mass_start_and_rates() -> None:
    line = PlantSettings(agent=2, mass=3.0, initial_position=(1.0, 2.0, 0.0)).summary()
    assert line.startswith("quad2: nonlinear model, m = 3.0 kg, at [1.0, 2.0, 0.0] m, "
                           "100 Hz odometry, RK4 step ")
