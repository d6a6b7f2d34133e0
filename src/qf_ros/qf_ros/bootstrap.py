"""Start a node module as ``__main__`` with Ctrl-C handled from the first instruction.

    python -m qf_ros.bootstrap qf_agent.agent_node --ros-args ...

This is what ``run_mission.py`` starts for a node alone in a process. It runs
the same module ``ros2 run`` runs, but a SIGINT or SIGTERM that arrives while
the module still imports ends the process quietly (exit 128 + signal) instead
of with a KeyboardInterrupt traceback; once rclpy is up, the node's own
``main`` (:func:`qf_ros.lifecycle.run_node`) takes the signals over.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import runpy
import signal
import sys
from types import FrameType

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _exit_quietly(signum: int, frame: FrameType | None) -> None:
    """Before rclpy is up: end the process at once, with no traceback (exit 128 + signal).

    ``os._exit``, not ``SystemExit``: an exception raised while a C extension
    initialises (rclpy's ``_rclpy_pybind11`` runs Python code as it loads) comes
    back as "ImportError: initialization failed" with two tracebacks. Nothing
    is open yet that needs closing; the output so far is flushed.
    """
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(128 + signum)


def exit_quietly_on_stop_signals() -> None:
    """Until rclpy takes the signals over, SIGINT and SIGTERM end the process quietly.

    A Ctrl-C that arrives while a node process still imports its modules (scipy,
    python-control: seconds on a loaded machine) would otherwise print a
    KeyboardInterrupt traceback and end with code 1. This module imports
    nothing but the standard library, so it can run first.

    At exit the signals are ignored: Python's finalization puts the default
    actions back, so a second Ctrl-C in the last tenths of a second would kill
    the exiting process (exit code -2, not 130) after it had stopped cleanly.
    """
    for signum in STOP_SIGNALS:
        signal.signal(signum, _exit_quietly)
    atexit.register(ignore_stop_signals)


def ignore_stop_signals() -> None:
    """Ignore SIGINT and SIGTERM from now on: the process has stopped and only exits."""
    for signum in STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)


def main() -> None:
    exit_quietly_on_stop_signals()
    if len(sys.argv) < 2:
        raise SystemExit("usage: python -m qf_ros.bootstrap MODULE [ARGS...]")
    module = sys.argv[1]
    sys.argv = [module, *sys.argv[2:]]
    runpy.run_module(module, run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main()
