"""Stop signals at the very end of a process: ignored, so a late second Ctrl-C cannot kill it.

CPython's finalization puts SIG_DFL back for every signal that has a Python
handler, but leaves an ignored one ignored. A second Ctrl-C that lands there
killed ``run_mission.py`` with -2 instead of its exit code 130 (seen in CI).
"""

from __future__ import annotations

import subprocess
import sys

# The first atexit hook registered runs last, after qf's own hooks.
PROBE = """
import atexit, signal
atexit.register(lambda: print(signal.getsignal(signal.SIGINT) == signal.SIG_IGN,
                              signal.getsignal(signal.SIGTERM) == signal.SIG_IGN))
{setup}
"""


def _disposition_at_exit(setup: str) -> str:
    done = subprocess.run([sys.executable, "-c", PROBE.format(setup=setup)],
                          capture_output=True, text=True, timeout=60, check=True)
    return done.stdout.strip()


def test_bootstrapped_process_ignores_stop_signals_at_exit() -> None:
    setup = ("from qf_ros.bootstrap import exit_quietly_on_stop_signals\n"
             "exit_quietly_on_stop_signals()")
    assert _disposition_at_exit(setup) == "True True"


def test_run_script_ignores_stop_signals_at_exit() -> None:
    setup = "from qf_bringup.run import StopRequest\nStopRequest().install()"
    assert _disposition_at_exit(setup) == "True True"


def test_probe_sees_a_python_handler() -> None:
    """The probe itself can fail: a handler left in place is not SIG_IGN."""
    setup = "signal.signal(signal.SIGINT, lambda *_: None)"
    assert _disposition_at_exit(setup) == "False False"


def test_a_stop_signal_before_rclpy_ends_the_process_even_inside_a_handler() -> None:
    """No exception that code (or a C extension's init) could catch and turn into a traceback."""
    script = """
import os, signal, sys, time
from qf_ros.bootstrap import exit_quietly_on_stop_signals
exit_quietly_on_stop_signals()
print("started", flush=True)
try:
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(5)
except BaseException as error:  # what an import machinery does with an exception
    print("caught", type(error).__name__, flush=True)
    sys.exit(1)
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 130, done.stderr
    assert done.stdout.split() == ["started"]
    assert "Traceback" not in done.stderr
