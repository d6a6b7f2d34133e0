"""The only place of qf_agent that knows message fields."""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Vector3
from nav_msgs.msg import Odometry
from numpy.typing import NDArray

from qf_common.frames import body_to_world, euler_from_quaternion, euler_rates_from_body_rates
from qf_common.stamps import seconds
from qf_interfaces.msg import CommandRelay, ControlInput, VirtualLeaderCommand

from .failover.source_selection import Command

FloatArray = NDArray[np.float64]


def state_from_odometry(msg: Odometry) -> FloatArray:
    """x_q = [x, ẋ, y, ẏ, z, ż, ψ, ψ̇, θ, θ̇, φ, φ̇] (paper order) from Odometry.

    The pose is in ``world``; the twist is in the body frame (REP 105) and is
    rotated back to world velocities and Euler rates.
    """
    p = msg.pose.pose.position
    q = msg.pose.pose.orientation
    yaw, pitch, roll = euler_from_quaternion(q.x, q.y, q.z, q.w)
    v = msg.twist.twist.linear
    w = msg.twist.twist.angular
    vx, vy, vz = body_to_world(yaw, pitch, roll, (v.x, v.y, v.z))
    yaw_rate, pitch_rate, roll_rate = euler_rates_from_body_rates((w.x, w.y, w.z), pitch, roll)
    return np.array(
        [p.x, vx, p.y, vy, p.z, vz, yaw, yaw_rate, pitch, pitch_rate, roll, roll_rate], dtype=float
    )


def command_from_message(msg: VirtualLeaderCommand) -> Command:
    """The source-selection view of a VirtualLeaderCommand.

    :raises ValueError: on non-finite fields (the message is then refused).
    """
    return Command(
        station=msg.station,
        seq=int(msg.seq),
        phase=msg.phase,
        mission_time=float(msg.mission_time),
        position=(msg.position.x, msg.position.y, msg.position.z),
        yaw=float(msg.yaw),
        stamp=seconds(msg.header.stamp),
    )


def relay_message(
    command: VirtualLeaderCommand, agent: int, position: FloatArray, stamp: Time
) -> CommandRelay:
    """A CommandRelay carrying ``command`` exactly as it was received."""
    msg = CommandRelay()
    msg.header.stamp = stamp
    msg.header.frame_id = "world"
    msg.relayed_by = agent
    msg.relayer_position = point(position)
    msg.command = command
    return msg


def control_message(control: FloatArray, stamp: Time) -> ControlInput:
    """ControlInput of Υ = [u − m g, τ_ψ, τ_θ, τ_φ]."""
    msg = ControlInput()
    msg.header.stamp = stamp
    msg.thrust, msg.tau_yaw, msg.tau_pitch, msg.tau_roll = (float(u) for u in control)
    return msg


def point(values: FloatArray) -> Point:
    return Point(x=float(values[0]), y=float(values[1]), z=float(values[2]))


def vector(values: FloatArray) -> Vector3:
    return Vector3(x=float(values[0]), y=float(values[1]), z=float(values[2]))


def position_of(msg: Point) -> FloatArray:
    return np.array([msg.x, msg.y, msg.z], dtype=float)


def all_finite(values: FloatArray) -> bool:
    return all(math.isfinite(v) for v in values)
