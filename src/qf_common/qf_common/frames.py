"""Rotations between the paper's Euler angles and ROS conventions.

The paper's attitude is (psi, theta, phi) = (yaw, pitch, roll) [rad], applied
Z-Y-X: R = Rz(psi) Ry(theta) Rx(phi) maps body to world (ENU, z up). Odometry
carries the orientation as that quaternion and the twist in the body frame
(REP 105: twist in ``child_frame_id``); these helpers convert both ways.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def quaternion_from_euler(yaw: float, pitch: float, roll: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def euler_from_quaternion(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """(yaw, pitch, roll) [rad] of a unit quaternion, Z-Y-X; pitch in [-pi/2, pi/2]."""
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    return yaw, pitch, roll


def rotation_matrix(yaw: float, pitch: float, roll: float) -> FloatArray:
    """R = Rz(yaw) Ry(pitch) Rx(roll): body vector to world vector."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def euler_rate_matrix(pitch: float, roll: float) -> FloatArray:
    """W with omega_body = W [roll_rate, pitch_rate, yaw_rate] for Z-Y-X angles."""
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    return np.array(
        [
            [1.0, 0.0, -sp],
            [0.0, cr, sr * cp],
            [0.0, -sr, cr * cp],
        ]
    )


def body_rates_from_euler_rates(
    yaw_rate: float, pitch_rate: float, roll_rate: float, pitch: float, roll: float
) -> FloatArray:
    """Body angular velocity (p, q, r) [rad/s] from Euler angle rates [rad/s]."""
    return euler_rate_matrix(pitch, roll) @ np.array([roll_rate, pitch_rate, yaw_rate])


def euler_rates_from_body_rates(
    body_rates: FloatArray, pitch: float, roll: float
) -> tuple[float, float, float]:
    """(yaw_rate, pitch_rate, roll_rate) [rad/s] from body rates (p, q, r) [rad/s].

    Singular at pitch = +-pi/2 (gimbal lock), far outside the flight envelope.
    """
    roll_rate, pitch_rate, yaw_rate = np.linalg.solve(euler_rate_matrix(pitch, roll), body_rates)
    return float(yaw_rate), float(pitch_rate), float(roll_rate)
