"""Round trips through qf_agent.conversions: message -> core types -> message."""

from __future__ import annotations

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from numpy.testing import assert_allclose

from qf_agent import conversions as cv
from qf_agent.agent_core import AgentReport
from qf_common.vocabulary import AgentMode, CommandSource, Phase, Scheme, relay_source
from qf_interfaces.msg import VirtualLeaderCommand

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
    msg = cv.relay_message(uplink(), 4, np.array([1.0, 2.0, 3.0]), STAMP)
    assert msg.relayed_by == 4 and msg.header.frame_id == "world"
    assert_allclose(cv.position_of(msg.relayer_position), [1.0, 2.0, 3.0])
    assert cv.command_from_message(msg.command, 5) == cv.command_from_message(uplink(), 5)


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
    relayed = cv.relay_message(msg, 4, np.array([1.0, 2.0, 3.0]), STAMP).command
    assert cv.command_from_message(relayed, 5) == command
    msg.acceleration.z = math.inf
    with pytest.raises(ValueError, match="acceleration"):
        cv.command_from_message(msg, 5)
