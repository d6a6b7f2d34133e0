"""Micro-benchmark of the recorder's side: CPU per message received from another process.

``python -m qf_bench.receive [--topics N] [--rate R] [--seconds S] [--repeat K]``
starts a publisher process that sends ``AgentStatus`` CDR bytes on ``N`` topics, ``R``
messages a second in all (the recorder's slow topics of the paper scenario: 7
statuses at 10 Hz, 7 uplinks at 20 Hz and 2 heartbeats at 10 Hz, about 230 a
second on 16 topics), and receives them here on raw subscriptions, as the recorder
does (:mod:`qf_bag.recorder_node`), with each executor in turn:

* **lean**: :class:`qf_ros.executor.LeanExecutor`, what the recorder runs;
* **events**: rclpy's experimental ``EventsExecutor`` (C++ event queue, no wait set).

The recorder stays on the lean executor although events is cheaper here (about
27 % less CPU per message, load 5-7, 2026-12-22): run as the recorder's executor in
rclpy 7.1.6 (``rclpy.spin``) it never subscribed to a topic, so a lockstep run waited
for the recorder until its start-up timeout: its ``spin()`` runs no callback at all
(docs/performance.md, "EventsExecutor"), only ``spin_once()`` does, which is how this
benchmark drives it.

The figure is this process's CPU (every thread: DDS receive threads too) per message
received, the least of ``repeat`` windows of ``seconds`` each, the executors
alternating so load hits both alike. Each window has a fresh context and node on a
private domain (:data:`DOMAIN_ID`). Speed is only printed, never asserted.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from typing import Any

from .procs import machine_line

DOMAIN_ID = 107
"""Private ROS domain of the benchmark (run_mission.py picks 1-100)."""
MODULE = "qf_bench.receive"
TOPIC = "/bench_receive/t{}"
MATCH_TIMEOUT = 20.0  # [s] for discovery of the publisher


def _qos() -> Any:
    from qf_ros.qos import STATUS_QOS
    return STATUS_QOS


def publish(topics: int, rate: float) -> None:
    """Publish an ``AgentStatus``'s bytes on every topic in turn, ``rate`` a second in all."""
    import rclpy
    from rclpy.serialization import serialize_message

    from qf_interfaces.msg import AgentStatus
    from qf_ros.lean_node import LeanNode

    rclpy.init(domain_id=DOMAIN_ID)
    node = LeanNode("bench_receive_publisher")
    pubs = [node.create_publisher(AgentStatus, TOPIC.format(k), _qos()) for k in range(topics)]
    data = serialize_message(AgentStatus())
    period, due = topics / rate, time.monotonic()
    while True:
        for pub in pubs:
            pub.publish(data)
        due += period
        time.sleep(max(0.0, due - time.monotonic()))


def _executor(kind: str, context: Any) -> Any:
    if kind == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    from qf_ros.executor import LeanExecutor
    return LeanExecutor(context=context)


def window(kind: str, topics: int, seconds: float) -> float:
    """CPU [µs] of this process per message received over one window with ``kind``."""
    import rclpy
    from rclpy.context import Context

    from qf_interfaces.msg import AgentStatus
    from qf_ros.lean_node import LeanNode

    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    try:
        node = LeanNode(f"bench_receive_{kind}", context=context)
        received = [0]

        def count(_: bytes) -> None:
            received[0] += 1

        subs = [node.create_subscription(AgentStatus, TOPIC.format(k), count, _qos(), raw=True)
                for k in range(topics)]
        executor = _executor(kind, context)
        executor.add_node(node)
        deadline = time.monotonic() + MATCH_TIMEOUT
        while any(sub.get_publisher_count() == 0 for sub in subs) or received[0] < topics:
            if time.monotonic() > deadline:
                raise RuntimeError("the publisher process was not discovered")
            executor.spin_once(0.1)
        cpu, before, start = time.process_time(), received[0], time.monotonic()
        while time.monotonic() - start < seconds:
            executor.spin_once(0.1)
        spent, messages = time.process_time() - cpu, received[0] - before
        executor.shutdown()
        node.destroy_node()
        return 1e6 * spent / max(messages, 1)
    finally:
        rclpy.try_shutdown(context=context)


def measure(topics: int, rate: float, seconds: float, repeat: int,
            kinds: tuple[str, ...] = ("lean", "events")) -> dict[str, float]:
    """The least CPU per message [µs] of each executor, with a publisher process running."""
    publisher = subprocess.Popen([sys.executable, "-m", MODULE, "--publish",
                                  "--topics", str(topics), "--rate", str(rate)])
    try:
        best: dict[str, float] = {}
        for _ in range(repeat):
            for kind in kinds:
                us = window(kind, topics, seconds)
                best[kind] = min(best.get(kind, us), us)
        return best
    finally:
        publisher.terminate()
        publisher.wait(10)


def table(best: dict[str, float]) -> str:
    """The figures as a small text table."""
    return "\n".join([f"{'executor':<10} {'µs CPU per message received':>28}", "-" * 39]
                     + [f"{kind:<10} {us:>28.1f}" for kind, us in best.items()])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=f"python -m {MODULE}", description=__doc__.split(
        "\n")[0])
    parser.add_argument("--topics", type=int, default=16, help="topics (default 16)")
    parser.add_argument("--rate", type=float, default=230.0,
                        help="messages a second over all topics (default 230)")
    parser.add_argument("--seconds", type=float, default=5.0, help="per window (default 5)")
    parser.add_argument("--repeat", type=int, default=3, help="windows per executor (default 3)")
    parser.add_argument("--publish", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.publish:
        signal.signal(signal.SIGTERM, lambda *_: os._exit(0))  # ended by measure()
        publish(args.topics, args.rate)
        return 0
    print(f"{machine_line()}; {args.topics} topics, {args.rate:g} msg/s, best of {args.repeat} x "
          f"{args.seconds:g} s")
    print(table(measure(args.topics, args.rate, args.seconds, args.repeat)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
