"""The only place of qf_plant_sim that knows message fields."""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry

from qf_common.checks import FloatArray
from qf_common.frames import body_rates_from_euler_rates, quaternion_from_euler, world_to_body
from qf_common.names import WORLD_FRAME, body_frame
from qf_interfaces.msg import ControlInput


def control_from_message(msg: ControlInput) -> FloatArray:
    """Υ = [u − m g, τ_ψ, τ_θ, τ_φ] (eq. 3) from a ControlInput; NaN passes through."""
    return np.array([msg.thrust, msg.tau_yaw, msg.tau_pitch, msg.tau_roll], dtype=float)


def odometry_from_state(state: FloatArray, stamp: Time, agent: int) -> Odometry:
    """Odometry of x_q: pose in ``world`` (ENU), twist in the body frame (REP 105).

    Orientation is R = Rz(ψ) Ry(θ) Rx(φ); body rates come from the Euler rates.
    """
    (x, vx, y, vy, z, vz, yaw, yaw_rate, pitch, pitch_rate, roll, roll_rate) = state.tolist()
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = WORLD_FRAME
    msg.child_frame_id = body_frame(agent)
    pose = msg.pose.pose
    pose.position.x, pose.position.y, pose.position.z = x, y, z
    o = pose.orientation
    o.x, o.y, o.z, o.w = quaternion_from_euler(yaw, pitch, roll)
    twist = msg.twist.twist
    twist.linear.x, twist.linear.y, twist.linear.z = world_to_body(yaw, pitch, roll, (vx, vy, vz))
    twist.angular.x, twist.angular.y, twist.angular.z = body_rates_from_euler_rates(
        yaw_rate, pitch_rate, roll_rate, pitch, roll)
    return msg
