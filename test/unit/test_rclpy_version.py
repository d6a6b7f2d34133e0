"""qf_ros uses private names of rclpy, written for one version: a different rclpy fails here.

``qf_ros.rclpy_internals``, ``qf_ros.executor`` and ``qf_ros.actions`` read members
of rclpy's classes that rclpy may rename in any release. With another rclpy this
test says which version was found and what to check, instead of a run failing in
the middle of a flight.
"""

from __future__ import annotations

from qf_ros.rclpy_internals import RCLPY_VERSION, installed_rclpy_version, version_problem


def test_the_installed_rclpy_is_the_one_qf_ros_was_written_for() -> None:
    problem = version_problem()
    assert problem is None, problem


def test_the_version_is_read_from_rclpy_s_package_manifest() -> None:
    found = installed_rclpy_version()
    assert found.count(".") == 2 and all(part.isdigit() for part in found.split("."))
    assert RCLPY_VERSION.count(".") == 2
