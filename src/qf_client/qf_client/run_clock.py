"""Which clock a script sleeps and waits on: the run's (pure, no rclpy).

``run_mission.py --script`` tells the script in
:data:`~qf_core.names.SCRIPT_CLOCK_ENV` (``QF_CLOCK=wall|lockstep``). A script
started by hand against a running mission has no such variable: the client then looks
at the graph and takes sim time when ``/clock`` has a publisher (a lockstep run), else
the wall clock.
"""

from __future__ import annotations

from collections.abc import Mapping

from qf_core.names import SCRIPT_CLOCK_ENV
from qf_core.vocabulary import RunClock

CLOCK_TOPIC = "/clock"
"""``rosgraph_msgs/msg/Clock``: published by a lockstep run, never by a wall-clock one."""
SCRIPT_CLOCKS: tuple[RunClock, ...] = (RunClock.WALL, RunClock.LOCKSTEP)
"""The clocks a run flies on (``auto`` is settled before a run starts)."""


def clock_from_env(environ: Mapping[str, str]) -> RunClock | None:
    """The run's clock from :data:`SCRIPT_CLOCK_ENV`; None when it is not set.

    :raises ValueError: set to something else than ``wall`` or ``lockstep``.
    """
    value = environ.get(SCRIPT_CLOCK_ENV, "").strip()
    if not value:
        return None
    if value not in SCRIPT_CLOCKS:
        raise ValueError(f"{SCRIPT_CLOCK_ENV}: expected one of "
                         f"{', '.join(SCRIPT_CLOCKS)}, found {value!r}")
    return RunClock(value)


def uses_sim_time(clock: RunClock) -> bool:
    """True for the clock that is sim time over ``/clock``."""
    return clock == RunClock.LOCKSTEP
