"""The start-up measurement of ``run_mission.py --clock auto``: what this machine gives now.

Two costs in CPU time of this thread (the speed of the machine), and how much of a
core the measurement got, about a second in all, before any node starts
(:mod:`qf_bringup.clock_choice` decides from them):

* **maths** (c_maths): the pure work of one quadcopter-period, the plant's step and
  ``AgentCore.step`` in a closed loop (:func:`qf_bench.maths.fly`) over
  :data:`MATHS_STEPS` periods, for each kind of quadcopter of the mission (scheme,
  feed-forward), averaged over the fleet;
* **message** (c_msg): one raw ``Odometry`` published, waited for, taken and handed
  to its callback by qf's executor (:class:`~qf_ros.executor.LeanExecutor`), a
  loopback in one node on a private rclpy context in the run's domain: the median of
  :data:`REPEAT` batches of :data:`MESSAGES`.

Where no rclpy may start before the run (``run_multihost.py`` moves this process into
its ground host's network namespace before rclpy starts a thread), the loopback is
left out: c_msg is then c_maths times :data:`MESSAGE_PER_MATHS`, and the CPU share
that of a busy loop of :data:`SHARE_SPIN`.

The CPU share is the loopback's CPU time over its wall time (below 1 when other
threads shared its core, a CPU hog beside it for one); the load is the number of other
threads runnable on the machine meanwhile (``procs_running`` of ``/proc/stat``, less
this one, the mean of :data:`LOAD_SAMPLES` samples: the load now, where the 1-minute
load average would still count a run that just ended; ``os.getloadavg`` where there is
no ``/proc``); the cores are those this process may run on (``os.sched_getaffinity``:
a ``taskset`` counts) and those of the machine (``os.cpu_count``).
"""

from __future__ import annotations

import os
import statistics
import time
from collections import Counter
from typing import Final

import rclpy
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.serialization import serialize_message
from rclpy.signals import SignalHandlerOptions

from qf_bench.maths import fly
from qf_mission import Mission
from qf_ros.executor import LeanExecutor
from qf_ros.lean_node import LeanNode
from qf_ros.qos import ODOMETRY_QOS

from .clock_choice import MachineFigures

__all__ = ["MATHS_STEPS", "MESSAGES", "MESSAGE_PER_MATHS", "REPEAT", "Timed", "measure",
           "runnable_others", "spin_share", "time_maths", "time_messages"]

MATHS_STEPS: Final = 1000
"""Quadcopter-periods of the maths per kind of quadcopter."""
MESSAGES: Final = 300
"""Loopback messages per batch."""
REPEAT: Final = 3
"""Batches of the loopback; the median is kept."""
MATCH_TIMEOUT: Final = 5.0
"""[s; wall] for the loopback's publisher to match its own subscription."""
MESSAGE_PER_MATHS: Final = 0.47
"""c_msg / c_maths on the development machine (25 µs and 53 µs), for a measurement
without the loopback."""
SHARE_SPIN: Final = 0.2
"""[s; wall] of the busy loop that measures the CPU share without the loopback."""
LOAD_SAMPLES: Final = 10
"""Samples of the runnable threads, :data:`LOAD_SPACING` apart, after the loopback."""
LOAD_SPACING: Final = 0.01
"""[s; wall] between two samples of the runnable threads."""
RESEND_AFTER: Final = 0.1
"""[s; wall] a loopback message not taken by then is published again."""
TOPIC: Final = "/qf_calibration/odom"


class Timed:
    """Wall and CPU time [s] spent in the timed batches of a measurement."""

    def __init__(self) -> None:
        self.wall = 0.0
        self.cpu = 0.0

    def __enter__(self) -> Timed:
        self._start = (time.perf_counter(), time.thread_time())
        return self

    def __exit__(self, *_: object) -> None:
        self.wall += time.perf_counter() - self._start[0]
        self.cpu += time.thread_time() - self._start[1]

    @property
    def share(self) -> float:
        """CPU time over wall time, at most 1 (1 before anything was timed)."""
        return min(1.0, self.cpu / self.wall) if self.wall > 0 else 1.0


def time_maths(mission: Mission, steps: int = MATHS_STEPS) -> float:
    """c_maths [s; CPU] per quadcopter-period, each kind of the mission's quadcopters
    weighted by their number (CPU time: the time other threads take is not in it)."""
    kinds = Counter((str(f.scheme), bool(f.feedforward))
                    for f in mission.formations for _ in f.agents)
    total = sum(count * sum(fly(scheme, feedforward, steps)) / steps
                for (scheme, feedforward), count in kinds.items())
    return total / max(1, sum(kinds.values()))


def time_messages(domain: int, timed: Timed, count: int = MESSAGES,
                  repeat: int = REPEAT) -> float:
    """c_msg [s; CPU]: one loopback message (module docstring), the median of the batches;
    their wall and CPU time go to ``timed``.

    :param domain: the ROS domain of the loopback's private context (the run's: nothing
        of the run is up yet).
    :raises RuntimeError: when the loopback's publisher and subscription do not match.
    """
    context = Context()
    rclpy.init(context=context, domain_id=domain,
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = LeanNode("qf_calibration", context=context)
        executor = LeanExecutor(context=context)
        executor.add_node(node)
        taken = [0]

        def on_message(_data: bytes) -> None:
            taken[0] += 1

        publisher = node.create_publisher(Odometry, TOPIC, ODOMETRY_QOS)
        node.create_subscription(Odometry, TOPIC, on_message, ODOMETRY_QOS, raw=True)
        deadline = time.monotonic() + MATCH_TIMEOUT
        while publisher.get_subscription_count() == 0:
            if time.monotonic() > deadline:
                raise RuntimeError(f"the loopback on {TOPIC} did not match in "
                                   f"{MATCH_TIMEOUT:g} s")
            executor.spin_once(timeout_sec=0.01)
        data = serialize_message(Odometry())
        batches = []
        for _ in range(repeat):
            start = time.thread_time()
            with timed:
                for _ in range(count):
                    before = taken[0]
                    while taken[0] == before:  # best effort: sent again should it be lost
                        publisher.publish(data)
                        executor.spin_once(timeout_sec=RESEND_AFTER)
            batches.append((time.thread_time() - start) / count)
        executor.shutdown()
        node.destroy_node()
        return statistics.median(batches)
    finally:
        rclpy.try_shutdown(context=context)


def runnable_others(samples: int = LOAD_SAMPLES, spacing: float = LOAD_SPACING) -> float:
    """Threads runnable on the machine besides this one, the mean of ``samples``."""
    counts = []
    for _ in range(samples):
        try:
            with open("/proc/stat") as stat:
                running = next(int(line.split()[1]) for line in stat
                               if line.startswith("procs_running"))
        except (OSError, StopIteration, ValueError, IndexError):
            return os.getloadavg()[0]
        counts.append(max(0, running - 1))
        time.sleep(spacing)
    return statistics.fmean(counts)


def spin_share(duration: float = SHARE_SPIN) -> float:
    """CPU time over wall time of a busy loop of ``duration`` [s; wall]."""
    timed = Timed()
    with timed:
        end = time.perf_counter() + duration
        while time.perf_counter() < end:
            pass
    return timed.share


def measure(mission: Mission, domain: int, messages: bool = True) -> MachineFigures:
    """This machine's figures for ``mission`` (module docstring), in about a second.

    Sets ``ROS_AUTOMATIC_DISCOVERY_RANGE`` to ``LOCALHOST`` unless it is set, as the run
    does (:func:`qf_bringup.session.fly`).

    :param messages: time the rclpy loopback; False: estimate c_msg from c_maths.
    """
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    maths = time_maths(mission)
    if messages:
        timed = Timed()
        message, share = time_messages(domain, timed), timed.share
    else:
        message, share = MESSAGE_PER_MATHS * maths, spin_share()
    return MachineFigures(maths, message, len(os.sched_getaffinity(0)), share,
                          runnable_others(), os.cpu_count() or 1)
