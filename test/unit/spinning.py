"""Spinning a private executor until a condition holds, for the node tests."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


def spin_until(executor: Any, done: Callable[[], bool], timeout: float,
               step: float = 0.05) -> None:
    """Spin ``executor`` (an rclpy executor) until ``done()``; fail after ``timeout`` [s; wall].

    :param step: the longest single wait for work [s].
    """
    deadline = time.monotonic() + timeout
    while not done():
        assert time.monotonic() < deadline, "timed out"
        executor.spin_once(timeout_sec=step)
