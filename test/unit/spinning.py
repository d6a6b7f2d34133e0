"""Spinning a private executor until a condition holds, for the node tests."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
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


@contextlib.contextmanager
def private_context(domain_id: int) -> Iterator[Any]:
    """An rclpy ``Context`` of its own on ``domain_id`` (outside run_mission.py's 1-100),
    shut down at the end: the node tests' graph, apart from any run's."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)
