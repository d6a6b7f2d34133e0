"""The Jazzy main() idiom shared by every qf node executable."""

from __future__ import annotations

import signal
from collections.abc import Callable, Sequence
from types import FrameType

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from .bootstrap import STOP_SIGNALS, exit_quietly_on_stop_signals
from .executor import LeanExecutor

__all__ = ["exit_quietly_on_stop_signals", "leave_stop_signals_to_rclpy", "run_node"]


def _leave_to_rclpy(signum: int, frame: FrameType | None) -> None:
    """Python-level handler that does nothing: rclpy's own handler does the shutdown."""


def leave_stop_signals_to_rclpy() -> None:
    """Call right before ``rclpy.init``: rclpy's handler shuts the context down, spin ends.

    rclpy installs its own handlers for SIGINT and SIGTERM and chains to the
    ones it finds, so the Python-level handlers must be in place first: set
    after ``rclpy.init``, they would replace rclpy's and the node would never
    stop. A signal between this call and ``rclpy.init`` is lost; the run
    script sends it again.

    Python's default SIGINT handler would also raise KeyboardInterrupt at an
    arbitrary point, e.g. inside ``take_message``, where pybind turns it into
    "RuntimeError: Unable to convert call argument".
    """
    for signum in STOP_SIGNALS:
        signal.signal(signum, _leave_to_rclpy)


class _Executor(LeanExecutor):
    """The lean executor, safe to collect when a stop signal cut its constructor short.

    A SIGTERM while ``Executor.__init__`` runs leaves an object without
    ``_sigint_gc``, whose ``__del__`` then prints a traceback; the class default
    gives it one to read.
    """

    _sigint_gc = None  # type: ignore[assignment]  # read by __del__ only


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Init rclpy, build the node, spin until Ctrl-C or shutdown, clean up.

    A node whose parameters are refused raises ``ValueError`` from its
    constructor; the message is logged and the process exits with code 2
    before anything flies. A node that ends its own spin (shutting its context
    down) exits with its ``exit_status`` attribute, if it has one.
    """
    leave_stop_signals_to_rclpy()
    rclpy.init(args=list(args) if args is not None else None)
    try:
        node = factory()
    except ValueError as error:  # refused parameters or mission: nothing flies
        rclpy.logging.get_logger("qf").fatal(str(error))
        rclpy.try_shutdown()
        return 2
    except Exception:
        if rclpy.ok():
            raise
        return 0  # stopped while the node was being built: nothing to clean up
    try:
        # rclpy.spin, as in ros2/examples: an executor shut down by hand in
        # ``finally`` can race rclpy's signal thread, which still triggers its
        # guard condition after Ctrl-C (a segfault in rcl_trigger_guard_condition)
        rclpy.spin(node, _Executor())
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
    return int(getattr(node, "exit_status", 0))  # a node that stopped itself says why
