"""Behaviour of the rotations between the paper's Z-Y-X Euler angles and ROS conventions.

Closed-form checks: quarter turns about each axis map the body axes where the
right-hand rule puts them (world ENU, z up), R = Rz(yaw) Ry(pitch) Rx(roll) against
the product of the elementary rotations and against the rotation matrix of the
quaternion, round trips Euler <-> quaternion, body <-> world and Euler rates <->
body rates, and body rates against the kinematic relation [w]x = R^T dR/dt by
central differences. Tolerances: 1e-12 for closed forms, 1e-6 for the differences.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from numpy.testing import assert_allclose

from qf_core.frames import (
    body_rates_from_euler_rates,
    body_to_world,
    euler_from_quaternion,
    euler_rates_from_body_rates,
    quaternion_from_euler,
    rotation_matrix,
    world_to_body,
)

TOL = 1e-12
HALF_PI = math.pi / 2


def random_attitudes(n: int = 50, seed: int = 7) -> list[tuple[float, float, float]]:
    """(yaw, pitch, roll) [rad] with pitch away from gimbal lock (|pitch| < 1.5 rad)."""
    rng = random.Random(seed)
    return [(rng.uniform(-math.pi, math.pi), rng.uniform(-1.5, 1.5),
             rng.uniform(-math.pi, math.pi)) for _ in range(n)]


def rz(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


def ry(a: float) -> np.ndarray:
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


def rx(a: float) -> np.ndarray:
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def matrix_of_quaternion(x: float, y: float, z: float, w: float) -> np.ndarray:
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


# -- known rotations ----------------------------------------------------------------

@pytest.mark.parametrize("angles, body, world", [
    ((HALF_PI, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),   # yaw left: nose to +y
    ((0.0, HALF_PI, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0)),  # pitch +: nose down
    ((0.0, 0.0, HALF_PI), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),   # roll +: left wing up
    ((0.0, 0.0, 0.0), (1.0, 2.0, 3.0), (1.0, 2.0, 3.0)),       # level: identity
])
def test_quarter_turns_map_body_axes_by_the_right_hand_rule(angles, body, world):
    assert_allclose(body_to_world(*angles, body), world, atol=TOL)
    assert_allclose(world_to_body(*angles, world), body, atol=TOL)


def test_rotation_matrix_is_rz_ry_rx_and_a_proper_rotation():
    for yaw, pitch, roll in random_attitudes():
        r = np.array(rotation_matrix(yaw, pitch, roll))
        assert_allclose(r, rz(yaw) @ ry(pitch) @ rx(roll), atol=TOL)
        assert_allclose(r.T @ r, np.eye(3), atol=TOL)
        assert np.linalg.det(r) == pytest.approx(1.0, abs=TOL)


@pytest.mark.parametrize("angles, quaternion", [
    ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
    ((HALF_PI, 0.0, 0.0), (0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5))),
    ((0.0, HALF_PI, 0.0), (0.0, math.sqrt(0.5), 0.0, math.sqrt(0.5))),
    ((0.0, 0.0, math.pi), (1.0, 0.0, 0.0, 0.0)),
])
def test_quaternion_of_known_rotations(angles, quaternion):
    assert_allclose(quaternion_from_euler(*angles), quaternion, atol=TOL)


# -- round trips --------------------------------------------------------------------

def test_quaternion_is_unit_and_rotates_like_the_euler_matrix():
    for yaw, pitch, roll in random_attitudes():
        q = quaternion_from_euler(yaw, pitch, roll)
        assert math.fsum(c * c for c in q) == pytest.approx(1.0, abs=TOL)
        assert_allclose(matrix_of_quaternion(*q), rotation_matrix(yaw, pitch, roll), atol=TOL)


def test_euler_to_quaternion_and_back_returns_the_angles():
    for angles in random_attitudes():
        assert_allclose(euler_from_quaternion(*quaternion_from_euler(*angles)), angles,
                        atol=1e-9)


def test_a_quaternion_and_its_negative_give_the_same_angles():
    q = quaternion_from_euler(0.4, -0.2, 1.1)
    assert_allclose(euler_from_quaternion(*(-c for c in q)), euler_from_quaternion(*q),
                    atol=TOL)


def test_pitch_is_clamped_at_gimbal_lock_despite_rounding():
    x, y, z, w = quaternion_from_euler(0.0, HALF_PI, 0.0)
    scale = 1.0 + 1e-15  # 2 (w y - z x) slightly above 1
    _, pitch, _ = euler_from_quaternion(x * scale, y * scale, z * scale, w * scale)
    assert pitch == pytest.approx(HALF_PI, abs=1e-6)


def test_body_to_world_and_back_is_the_identity():
    rng = random.Random(11)
    for angles in random_attitudes():
        v = (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-5, 5))
        assert_allclose(world_to_body(*angles, body_to_world(*angles, v)), v, atol=TOL)
        assert_allclose(body_to_world(*angles, v),
                        np.array(rotation_matrix(*angles)) @ np.array(v), atol=TOL)


# -- angular rates ------------------------------------------------------------------

def test_level_body_rates_are_the_euler_rates():
    assert_allclose(body_rates_from_euler_rates(0.3, -0.2, 0.1, 0.0, 0.0), (0.1, -0.2, 0.3),
                    atol=TOL)


def test_pure_yaw_rate_when_pitched_shows_in_roll_and_yaw_body_rates():
    # p = -psi' sin(theta), q = psi' sin(phi) cos(theta), r = psi' cos(phi) cos(theta)
    p, q, r = body_rates_from_euler_rates(1.0, 0.0, 0.0, math.pi / 6, 0.0)
    assert (p, q, r) == pytest.approx((-0.5, 0.0, math.sqrt(3) / 2), abs=TOL)


def test_euler_rates_to_body_rates_and_back_is_the_identity():
    rng = random.Random(13)
    for _, pitch, roll in random_attitudes():
        rates = (rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-2, 2))
        body = body_rates_from_euler_rates(*rates, pitch, roll)
        assert_allclose(euler_rates_from_body_rates(body, pitch, roll), rates, atol=1e-9)


def test_body_rates_satisfy_the_attitude_kinematics_by_central_differences():
    """[w]x = R^T dR/dt, with R(t) = R(angles + rates t) differentiated at t = 0."""
    h = 1e-6
    rng = random.Random(17)
    for angles in random_attitudes(20):
        rates = np.array([rng.uniform(-1, 1) for _ in range(3)])
        plus = np.array(rotation_matrix(*(np.array(angles) + rates * h)))
        minus = np.array(rotation_matrix(*(np.array(angles) - rates * h)))
        skew = np.array(rotation_matrix(*angles)).T @ (plus - minus) / (2 * h)
        omega = (skew[2, 1], skew[0, 2], skew[1, 0])
        assert_allclose(body_rates_from_euler_rates(*rates, angles[1], angles[2]), omega,
                        atol=1e-6)
