"""Rotations between the paper's Euler angles and ROS conventions.

The paper's attitude is (psi, theta, phi) = (yaw, pitch, roll) [rad], applied
Z-Y-X: R = Rz(psi) Ry(theta) Rx(phi) maps body to world (ENU, z up). Odometry
carries the orientation as that quaternion and the twist in the body frame
(REP 105: twist in ``child_frame_id``); these helpers convert both ways.

Plain floats and tuples, no numpy: they run twice per odometry message on the
hot path of every plant and agent, where numpy's per-call overhead dominates.
"""

from __future__ import annotations

import math

Vector3 = tuple[float, float, float]
Matrix3 = tuple[Vector3, Vector3, Vector3]
Quaternion = tuple[float, float, float, float]
"""(x, y, z, w), the order of ``geometry_msgs/Quaternion``."""


def quaternion_from_euler(yaw: float, pitch: float, roll: float) -> Quaternion:
    """Quaternion (x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll); angles in [rad]."""
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def euler_from_quaternion(x: float, y: float, z: float, w: float) -> Vector3:
    """(yaw, pitch, roll) [rad] of a unit quaternion, Z-Y-X; pitch in [-pi/2, pi/2]."""
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    return yaw, pitch, roll


def rotation_matrix(yaw: float, pitch: float, roll: float) -> Matrix3:
    """R = Rz(yaw) Ry(pitch) Rx(roll): body vector to world vector, rows of R."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    return (
        (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        (-sp, cp * sr, cp * cr),
    )


def body_to_world(yaw: float, pitch: float, roll: float, v: Vector3) -> Vector3:
    """R v: a body-frame vector in the world frame."""
    r = rotation_matrix(yaw, pitch, roll)
    return (
        r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
        r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
        r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
    )


def world_to_body(yaw: float, pitch: float, roll: float, v: Vector3) -> Vector3:
    """R^T v: a world-frame vector in the body frame."""
    r = rotation_matrix(yaw, pitch, roll)
    return (
        r[0][0] * v[0] + r[1][0] * v[1] + r[2][0] * v[2],
        r[0][1] * v[0] + r[1][1] * v[1] + r[2][1] * v[2],
        r[0][2] * v[0] + r[1][2] * v[1] + r[2][2] * v[2],
    )


def body_rates_from_euler_rates(
    yaw_rate: float, pitch_rate: float, roll_rate: float, pitch: float, roll: float
) -> Vector3:
    """Body angular velocity (p, q, r) [rad/s] from Z-Y-X Euler angle rates [rad/s].

    p = phi' - psi' sin(theta), q = theta' cos(phi) + psi' sin(phi) cos(theta),
    r = -theta' sin(phi) + psi' cos(phi) cos(theta).
    """
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    return (
        roll_rate - sp * yaw_rate,
        cr * pitch_rate + sr * cp * yaw_rate,
        -sr * pitch_rate + cr * cp * yaw_rate,
    )


def euler_rates_from_body_rates(body_rates: Vector3, pitch: float, roll: float) -> Vector3:
    """(yaw_rate, pitch_rate, roll_rate) [rad/s] from body rates (p, q, r) [rad/s].

    The inverse of :func:`body_rates_from_euler_rates`; singular at
    pitch = +-pi/2 (gimbal lock), far outside the flight envelope.
    """
    p, q, r = body_rates
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    yaw_rate = (sr * q + cr * r) / cp
    pitch_rate = cr * q - sr * r
    roll_rate = p + sp * yaw_rate
    return yaw_rate, pitch_rate, roll_rate
