"""The only place of qf_plant_sim that knows message fields."""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock

from qf_core.checks import FloatArray
from qf_core.frames import body_rates_from_euler_rates, quaternion_from_euler, world_to_body
from qf_core.names import WORLD_FRAME, body_frame, tf_body_frame
from qf_interfaces.msg import ControlInput
from qf_ros.cdr import OdometryEncoder, TransformEncoder, decode_control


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


class OdometryWriter:
    """Serialized Odometry of x_q for one quadcopter: the fast path of
    :func:`odometry_from_state`, for ``Publisher.publish(bytes)``.

    Same frames and formulas (pose in ``world``, twist in ``quad{i}/base_link``,
    REP 105); the bytes equal ``serialize_message(odometry_from_state(state,
    time_of(stamp_ns), agent))`` but for padding, which is zeros here.

    :param agent: the quadcopter, whose body frame is the ``child_frame_id``.
    """

    def __init__(self, agent: int) -> None:
        self._encoder = OdometryEncoder(WORLD_FRAME, body_frame(agent))

    def encode(self, state: FloatArray, stamp_ns: int) -> bytes:
        """CDR of the Odometry of ``state`` (x_q, paper order), stamped ``stamp_ns`` [ns].

        :raises qf_ros.cdr.CdrError: on a stamp outside builtin_interfaces/Time.
        """
        (x, vx, y, vy, z, vz, yaw, yaw_rate, pitch, pitch_rate, roll, roll_rate) = state.tolist()
        return self._encoder.encode(
            stamp_ns, (x, y, z), quaternion_from_euler(yaw, pitch, roll),
            world_to_body(yaw, pitch, roll, (vx, vy, vz)),
            body_rates_from_euler_rates(yaw_rate, pitch_rate, roll_rate, pitch, roll))


class TransformWriter:
    """Serialized ``/tf`` of one quadcopter: ``world`` -> ``formation{F}/quad{i}/base_link``,
    the pose of its odometry (position [m; world ENU], R = Rz(ψ) Ry(θ) Rx(φ)).

    :param formation: the quadcopter's formation.
    :param agent: the quadcopter.
    """

    def __init__(self, formation: int, agent: int) -> None:
        self._encoder = TransformEncoder(WORLD_FRAME, tf_body_frame(formation, agent))

    def encode(self, state: FloatArray, stamp_ns: int) -> bytes:
        """CDR of the TFMessage of ``state`` (x_q, paper order), stamped ``stamp_ns`` [ns].

        :raises qf_ros.cdr.CdrError: on a stamp outside builtin_interfaces/Time.
        """
        (x, _, y, _, z, _, yaw, _, pitch, _, roll, _) = state.tolist()
        return self._encoder.encode(stamp_ns, (x, y, z), quaternion_from_euler(yaw, pitch, roll))


def control_from_bytes(buf: bytes) -> tuple[FloatArray, str, int]:
    """Υ = [u − m g, τ_ψ, τ_θ, τ_φ] (eq. 3), ``header.frame_id`` and stamp [ns]
    of a serialized ControlInput (a raw subscription's bytes); NaN passes through.

    The fast path of :func:`control_from_message` with ``msg.header``.

    :raises qf_ros.cdr.CdrError: on bytes that are not a ControlInput.
    """
    c = decode_control(buf)
    return (np.array([c.thrust, c.tau_yaw, c.tau_pitch, c.tau_roll], dtype=float), c.frame_id,
            c.stamp_ns)


def step_end(msg: Clock) -> Time:
    """The end t_k + h of a ``/lockstep/step`` [sim time]: what the plant integrates to,
    stamps its odometry with and acknowledges."""
    return msg.clock
