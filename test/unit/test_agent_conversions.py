"""Round trips through qf_agent.conversions: message -> core types -> message."""

from __future__ import annotations

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from cdr_reference import zero_padding
from geometry_msgs.msg import Point
from nav_msgs.msg import Odometry
from numpy.testing import assert_allclose
from rclpy.serialization import deserialize_message, serialize_message

from qf_agent import conversions as cv
from qf_agent.agent_core import AgentReport
from qf_core.stamps import time_of
from qf_core.vocabulary import AgentMode, CommandSource, Phase, Scheme, relay_source
from qf_interfaces.msg import VirtualLeaderCommand
from qf_ros.cdr import CdrError

STAMP = Time(sec=12, nanosec=250_000_000)


def report(**changes: object) -> AgentReport:
    fields: dict[str, object] = dict(
        agent=5, formation=2, scheme=Scheme.MODEL_FOLLOWING, command_source=relay_source(4),
        mode=AgentMode.TRACKING, station="formation2/ground_station", phase=Phase.TRACK,
        command_age=0.04, commanded_position=(30.0, 20.0, 6.0), reference=(29.5, 19.8, 6.1),
        position=(29.0, 19.0, 6.2), yaw=0.3, tracking_error=(-0.5, -0.8, 0.1),
        formation_error=(-1.0, -1.0, 0.2), control_effort=1.5, nearest_neighbour=7,
        nearest_neighbour_distance=21.5)
    fields.update(changes)
    return AgentReport(**fields)  # type: ignore[arg-type]


def uplink() -> VirtualLeaderCommand:
    msg = VirtualLeaderCommand(formation=2, station="formation2/ground_station", seq=41,
                               phase="track", mission_time=17.5, yaw=0.2)
    msg.header.stamp = STAMP
    msg.position.x, msg.position.y, msg.position.z = 3.0, -1.0, 6.0
    return msg


def test_status_round_trip_keeps_every_field() -> None:
    original = report()
    msg = cv.status_message(original, STAMP)
    assert msg.header.frame_id == "world" and msg.header.stamp == STAMP
    assert msg.command_source == "relay:quad4" and msg.mode == "tracking"
    assert cv.report_from_status(msg) == original


def test_status_without_odometry_carries_nan_position_and_no_neighbour() -> None:
    original = report(position=(math.nan,) * 3, yaw=math.nan, nearest_neighbour=0,
                      nearest_neighbour_distance=math.nan, command_source=CommandSource.NONE,
                      mode=AgentMode.WAITING, station="", phase="")
    back = cv.report_from_status(cv.status_message(original, STAMP))
    assert all(math.isnan(v) for v in back.position) and math.isnan(back.yaw)
    assert (back.nearest_neighbour, back.command_source, back.mode) == (0, "none", "waiting")


def test_command_from_an_uplink_message_keeps_its_fields() -> None:
    command = cv.command_from_message(uplink(), 5)
    assert (command.station, command.seq, command.phase) == ("formation2/ground_station", 41,
                                                             "track")
    assert command.position == (3.0, -1.0, 6.0)
    assert (command.mission_time, command.yaw, command.stamp) == (17.5, 0.2, 12.25)


def test_command_gives_each_agent_its_own_offset_and_releases_a_non_member() -> None:
    msg = uplink()
    msg.members = [4, 5]
    msg.offsets = [Point(x=1.0, y=2.0, z=0.0), Point(x=-3.0, y=4.0, z=1.0)]
    assert cv.command_from_message(msg, 5).offset == (-3.0, 4.0, 1.0)
    assert not cv.command_from_message(msg, 5).released
    assert cv.command_from_message(msg, 6).released
    assert cv.command_from_message(uplink(), 6).offset is None  # no table: own parameter
    msg.members = [4]
    with pytest.raises(ValueError, match="1 members but 2 offsets"):
        cv.command_from_message(msg, 4)


def test_non_finite_uplink_command_is_refused() -> None:
    msg = uplink()
    msg.position.y = math.nan
    with pytest.raises(ValueError, match="position"):
        cv.command_from_message(msg, 5)


def test_relay_carries_the_command_unchanged_with_the_relayer_position() -> None:
    msg = cv.relay_message(uplink(), 4, np.array([1.0, 2.0, 3.0]), STAMP, None)
    assert msg.relayed_by == 4 and msg.header.frame_id == "world"
    assert_allclose(cv.position_of(msg.relayer_position), [1.0, 2.0, 3.0])
    assert cv.command_from_message(msg.command, 5) == cv.command_from_message(uplink(), 5)


def test_a_relay_reads_back_as_its_relayer_its_command_and_where_it_was() -> None:
    msg = cv.relay_message(uplink(), 4, np.array([1.0, 2.0, 3.0]), STAMP, None)
    relayed_by, command = cv.relay_of(msg)
    assert relayed_by == 4 and command == uplink()
    assert cv.command_formation(command) == 2
    assert_allclose(cv.relayer_position(msg), [1.0, 2.0, 3.0])


def test_a_neighbour_status_gives_its_quadcopter_formation_and_position() -> None:
    agent, formation, position = cv.neighbour_of(cv.status_message(report(), STAMP))
    assert (agent, formation) == (5, 2)
    assert_allclose(position, [29.0, 19.0, 6.2])
    _, _, unknown = cv.neighbour_of(cv.status_message(report(position=(math.nan,) * 3), STAMP))
    assert np.all(np.isnan(unknown))  # no odometry yet: NaN, for the caller to ignore


def test_the_agent_takes_every_change_of_parameters() -> None:
    assert cv.parameters_taken().successful


def test_control_message_holds_the_control_vector_in_paper_order() -> None:
    msg = cv.control_message(np.array([1.5, -0.1, 0.2, -0.3]), STAMP, 3)
    assert msg.header.frame_id == "quad3/base_link"  # the plant it is meant for
    assert (msg.thrust, msg.tau_yaw, msg.tau_pitch, msg.tau_roll) == (1.5, -0.1, 0.2, -0.3)
    assert msg.header.stamp == STAMP


def test_the_leaders_rates_reach_the_agent_and_the_relay_unchanged() -> None:
    msg = uplink()
    msg.velocity.x, msg.velocity.y = 3.0, -0.5
    msg.acceleration.y = 0.25
    command = cv.command_from_message(msg, 5)
    assert command.velocity == (3.0, -0.5, 0.0) and command.acceleration == (0.0, 0.25, 0.0)
    relayed = cv.relay_message(msg, 4, np.array([1.0, 2.0, 3.0]), STAMP, None).command
    assert cv.command_from_message(relayed, 5) == command
    msg.acceleration.z = math.inf
    with pytest.raises(ValueError, match="acceleration"):
        cv.command_from_message(msg, 5)


def random_odometry(rng: np.random.Generator, stamp_ns: int) -> Odometry:
    """Odometry with a random unit quaternion, position and body-frame twist."""
    msg = Odometry()
    msg.header.stamp = time_of(stamp_ns)
    msg.header.frame_id, msg.child_frame_id = "world", "quad5/base_link"
    p, o, t = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    p.x, p.y, p.z = rng.uniform(-1e3, 1e3, 3).tolist()
    q = rng.normal(size=4)
    o.x, o.y, o.z, o.w = (q / np.linalg.norm(q)).tolist()
    t.linear.x, t.linear.y, t.linear.z = rng.uniform(-20.0, 20.0, 3).tolist()
    t.angular.x, t.angular.y, t.angular.z = rng.uniform(-5.0, 5.0, 3).tolist()
    msg.pose.covariance = rng.normal(size=36).tolist()
    return msg


def test_state_from_odometry_bytes_equals_state_from_odometry_bit_for_bit() -> None:
    rng = np.random.default_rng(11)
    for k in range(500):
        buf = serialize_message(random_odometry(rng, k * 10_000_000 + 3))
        state, stamp_ns = cv.state_from_odometry_bytes(buf)
        assert state.tobytes() == cv.state_from_odometry(
            deserialize_message(buf, Odometry)).tobytes()
        assert stamp_ns == k * 10_000_000 + 3


def test_state_from_odometry_bytes_refuses_bad_bytes_with_cdr_error() -> None:
    buf = serialize_message(random_odometry(np.random.default_rng(1), 0))
    with pytest.raises(CdrError, match="odometry"):
        cv.state_from_odometry_bytes(buf[:100])
    with pytest.raises(CdrError, match="not CDR little endian"):
        cv.state_from_odometry_bytes(b"\x00\x00" + buf[2:])


def test_control_writer_gives_the_bytes_of_control_message() -> None:
    rng = np.random.default_rng(12)
    for agent in (1, 7, 10):
        writer = cv.ControlWriter(agent)
        for k in range(100):
            control = rng.normal(0.0, 5.0, 4)
            control[k % 4] = (np.nan, np.inf, -0.0, 1e300)[k % 4]
            stamp = k * 10_000_000 - 5
            expected = serialize_message(cv.control_message(control, time_of(stamp), agent))
            assert writer.encode(control, stamp) == zero_padding(expected, 1)


def test_status_carries_the_rates_and_the_overrun_mode() -> None:
    original = report(mode=AgentMode.OVERRUN, control_rate=12.5, min_stable_rate=17.2,
                      law_period=0.08)
    msg = cv.status_message(original, STAMP)
    assert (msg.mode, msg.control_rate, msg.min_stable_rate, msg.law_period) == (
        "overrun", 12.5, 17.2, 0.08)
    assert cv.report_from_status(msg) == original
