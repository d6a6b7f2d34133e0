"""Micro-benchmark of carrying one odometry message between two nodes of a process.

``python -m qf_bench.handoff [--messages N] [--repeat R]`` prints the CPU
time per message [µs] of each way a composed process can carry the plant's
odometry (CDR bytes, :mod:`qf_ros.cdr`) to its agent's raw subscription:

* **DDS**: rclpy's ``Publisher.publish`` and the lean executor's take, in one
  process (what every composed process did before the local hand-off);
* **hand-off**: :class:`qf_ros.handoff.ProcessHandoff`, published and run by the
  same executor (no reader outside the process);
* **hand-off + recording**: the same, with the topic recorded where it is produced
  (:class:`qf_bag.produced.ProducedTopics`, a part of a scratch bag).

Each figure is the least of ``repeat`` runs of ``messages`` messages, each
published from a 1 kHz timer callback, so the executor's wake-ups (one per message
with the hand-off, up to two by DDS: the timer's and the take's) are in the figure,
as they are in a container. The machine is shared, so the least disturbed
run is the closest to the cost of the code. Speed is only printed, never asserted.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.qos import QoSProfile, ReliabilityPolicy

from qf_plant_sim.conversions import OdometryWriter
from qf_ros.executor import LeanExecutor
from qf_ros.handoff import ProcessHandoff
from qf_ros.lean_node import LeanNode

DOMAIN_ID = 110
"""Private ROS domain (run_mission.py picks 1-100)."""
QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
PERIOD = 0.001
"""[s; wall] between two published messages: a plant's timer, ten times faster."""


def _per_message(context: Any, handoff: ProcessHandoff | None, messages: int) -> float:
    """CPU time [µs] per odometry message carried plant -> agent in one process."""
    executor = LeanExecutor(context=context, handoff=handoff)
    plant = LeanNode("bench_plant", context=context, handoff=handoff)
    agent = LeanNode("bench_agent", context=context, handoff=handoff)
    received = [0]

    def on_odometry(data: bytes) -> None:
        received[0] += 1

    agent.create_subscription(Odometry, "/bench/odom", on_odometry, QOS, raw=True)
    publisher = plant.create_publisher(Odometry, "/bench/odom", QOS)
    data = OdometryWriter(1).encode(np.zeros(12), 0)
    published = [0]

    def tick() -> None:
        publisher.publish(data)
        published[0] += 1

    plant.create_timer(PERIOD, tick)
    executor.add_node(plant)
    executor.add_node(agent)
    deadline = time.monotonic() + 10.0
    while received[0] < 10 and time.monotonic() < deadline:  # discovery, first samples
        executor.spin_once(timeout_sec=0.01)
    start_cpu, start = time.process_time(), received[0]
    while received[0] - start < messages and time.monotonic() < deadline + 60.0:
        executor.spin_once(timeout_sec=0.01)
    if handoff is not None:
        handoff.drain()
    cpu = time.process_time() - start_cpu
    count = received[0] - start
    executor.shutdown()
    plant.destroy_node()
    agent.destroy_node()
    return 1e6 * cpu / max(count, 1)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--messages", type=int, default=3000)
    parser.add_argument("--repeat", type=int, default=5)
    options = parser.parse_args(argv)
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    try:
        with tempfile.TemporaryDirectory() as scratch:
            from qf_bag.produced import ProducedTopics

            def recorded() -> ProducedTopics:
                return ProducedTopics(Path(scratch) / "bag", f"part{time.monotonic_ns()}",
                                      ["/bench/odom"])

            ways: dict[str, Callable[[], ProcessHandoff | None]] = {
                "DDS": lambda: None, "hand-off": ProcessHandoff,
                "hand-off + recording": lambda: ProcessHandoff(recorded())}
            print(f"# carrying one odometry message in a process [µs CPU per message], "
                  f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
                  f"load {os.getloadavg()[0]:.2f}")
            for name, make in ways.items():
                best = min(_per_message(context, make(), options.messages)
                           for _ in range(options.repeat))
                print(f"{name:24s} {best:8.1f}")
    finally:
        rclpy.try_shutdown(context=context)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
