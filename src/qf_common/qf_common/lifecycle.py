"""The Jazzy main() idiom shared by every qf node executable."""

from __future__ import annotations

import signal
from collections.abc import Callable, Sequence
from types import FrameType

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


def _leave_sigint_to_rclpy(signum: int, frame: FrameType | None) -> None:
    """Python-level SIGINT handler that does nothing: rclpy's handler does the shutdown."""


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Init rclpy, build the node, spin until Ctrl-C or shutdown, clean up.

    A node whose parameters are refused raises ``ValueError`` from its
    constructor; the message is logged and the process exits with code 2
    before anything flies.
    """
    # rclpy's own SIGINT handler shuts the context down and spin ends with
    # ExternalShutdownException. Python's default handler would also raise
    # KeyboardInterrupt at an arbitrary point, e.g. inside take_message, where
    # pybind turns it into "RuntimeError: Unable to convert call argument".
    signal.signal(signal.SIGINT, _leave_sigint_to_rclpy)
    rclpy.init(args=list(args) if args is not None else None)
    try:
        node = factory()
    except ValueError as error:  # refused parameters or mission: nothing flies
        rclpy.logging.get_logger("qf").fatal(str(error))
        rclpy.try_shutdown()
        return 2
    try:
        # rclpy.spin, as in ros2/examples: an executor shut down by hand in
        # ``finally`` can race rclpy's signal thread, which still triggers its
        # guard condition after Ctrl-C (a segfault in rcl_trigger_guard_condition)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # A callback caught by the shutdown (publishing on a context that is
        # gone) ends with it; while the context is up it is a real fault.
        if rclpy.ok():
            raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
