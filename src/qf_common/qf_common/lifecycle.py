"""The Jazzy main() idiom shared by every qf node executable."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Init rclpy, build the node, spin until Ctrl-C or shutdown, clean up.

    A node whose parameters are refused raises ``ValueError`` from its
    constructor; the message is logged and the process exits with code 2
    before anything flies.
    """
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
    except RuntimeError:
        # A message taken while Ctrl-C shuts the context down fails inside
        # rclpy ("Unable to convert call argument"); that is the shutdown, not
        # a fault. While the context is still up it is a real error.
        if rclpy.ok():
            raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
