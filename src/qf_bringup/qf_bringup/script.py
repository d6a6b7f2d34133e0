"""``run_mission.py --script FILE``: a Python script run against the run; its exit code is
the run's.

The script starts once the graph is up, as ``python FILE`` with this interpreter, in the
run's environment: its ``ROS_DOMAIN_ID``, ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (``LOCALHOST``
unless set) and :data:`~qf_core.names.SCRIPT_CLOCK_ENV` (``QF_CLOCK=wall`` or
``lockstep``), which :class:`qf_client.Fleet` reads. It runs in the caller's working
directory; its stdout and stderr are run_mission's (the terminal), its stdin is not: it
runs in a process group of its own, so that a Ctrl-C reaches run_mission alone, which
then stops the script (SIGINT, a ``KeyboardInterrupt`` in it; SIGKILL after
:data:`STOP_TIMEOUT`) before it stops the nodes. A script is also told SIGTERM when
run_mission dies.
"""

from __future__ import annotations

import contextlib
import signal
import subprocess
import sys
from pathlib import Path

from qf_core.names import SCRIPT_CLOCK_ENV

from .processes import die_with_parent

STOP_TIMEOUT = 5.0
"""[s; wall] from the SIGINT that stops a script to its SIGKILL."""


def script_problem(path: Path) -> str | None:
    """Why ``path`` cannot be run as the script; None when it can."""
    if not path.exists():
        return f"--script {path}: no such file"
    if not path.is_file():
        return f"--script {path}: not a file"
    try:
        path.open("rb").close()
    except OSError as error:
        return f"--script {path}: cannot be read ({error.strerror})"
    return None


def exit_code(returncode: int) -> int:
    """A child's exit status as a shell says it: 128 + the signal for one killed by it."""
    return returncode if returncode >= 0 else 128 - returncode


class Script:
    """The script of a run, started by :meth:`start`.

    :param path: the Python file.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.popen: subprocess.Popen[bytes] | None = None
        self.stopped = False  # stopped by the run, not ended by itself

    def start(self, env: dict[str, str], clock: str) -> None:
        """Start ``python FILE`` in ``env`` (the run's) with the run's ``clock``."""
        self.popen = subprocess.Popen(
            [sys.executable, str(self.path)], env={**env, SCRIPT_CLOCK_ENV: clock},
            stdin=subprocess.DEVNULL, process_group=0, preexec_fn=die_with_parent)

    def poll(self) -> int | None:
        """Its exit code (:func:`exit_code`) once it has ended; None while it runs."""
        if self.popen is None or self.popen.poll() is None:
            return None
        return exit_code(self.popen.returncode)

    def stop(self) -> None:
        """End it if it still runs: SIGINT, SIGKILL after :data:`STOP_TIMEOUT`."""
        if self.popen is None or self.popen.poll() is not None:
            return
        self.stopped = True
        self.popen.send_signal(signal.SIGINT)
        try:
            self.popen.wait(STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                self.popen.kill()
            self.popen.wait()

    def verdict(self, prog: str) -> int:
        """The run's exit code: the script's, or 1 (said why) when the run ended first."""
        code = self.poll()
        if code is None or self.stopped:
            print(f"{prog}: the run ended before the script {self.path} did; it was stopped",
                  file=sys.stderr)
            return 1
        return code
