"""The bare rclpy baseline of qf's control path: a ping-pong between two processes.

    python -m qf_bench.pingpong --role echo
    python -m qf_bench.pingpong --role source --duration S --out FILE.json

``source`` publishes ``nav_msgs/Odometry`` on ``/bench/odom`` at ``--rate`` from a
timer, stamped with the node clock, with qf's odometry QoS; ``echo`` answers
every one at once with a ``qf_interfaces/ControlInput`` on ``/bench/control``
(qf's control QoS) carrying the odometry's stamp. The source writes the stamp
and receive time of each answer and the times its timer fired [ns since the
epoch], so :mod:`.stats` computes the round trip odometry -> control as the
bench does for a run, and the timer's own jitter. Nothing of qf's nodes runs.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

import rclpy
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from qf_interfaces.msg import ControlInput
from qf_ros.qos import CONTROL_QOS, ODOMETRY_QOS

ODOM_TOPIC = "/bench/odom"
CONTROL_TOPIC = "/bench/control"
MATCH_TIMEOUT = 30.0  # [s] to wait for the echo before giving up


class Echo(Node):
    """Answers each odometry with a control carrying its stamp."""

    def __init__(self) -> None:
        super().__init__("bench_echo")
        self._pub = self.create_publisher(ControlInput, CONTROL_TOPIC, CONTROL_QOS)
        self.create_subscription(Odometry, ODOM_TOPIC, self._on_odom, ODOMETRY_QOS)

    def _on_odom(self, msg: Odometry) -> None:
        reply = ControlInput()
        reply.header = msg.header
        self._pub.publish(reply)


class Source(Node):
    """Publishes odometry on a timer and notes when each answer arrives.

    :param rate: publishing rate [Hz].
    """

    def __init__(self, rate: float) -> None:
        super().__init__("bench_source")
        self.stamps: list[int] = []
        self.received: list[int] = []
        self.ticks: list[int] = []
        self.running = False
        self._pub = self.create_publisher(Odometry, ODOM_TOPIC, ODOMETRY_QOS)
        self._sub = self.create_subscription(ControlInput, CONTROL_TOPIC, self._on_control,
                                             CONTROL_QOS)
        self.create_timer(1.0 / rate, self._tick)

    @property
    def matched(self) -> bool:
        return self._pub.get_subscription_count() > 0 and self._sub.get_publisher_count() > 0

    def _tick(self) -> None:
        now = self.get_clock().now()
        msg = Odometry()
        msg.header.stamp = now.to_msg()
        msg.header.frame_id = "world"
        self._pub.publish(msg)
        if self.running:
            self.ticks.append(now.nanoseconds)

    def _on_control(self, msg: ControlInput) -> None:
        if self.running:
            self.received.append(self.get_clock().now().nanoseconds)
            self.stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("--role", choices=("source", "echo"), required=True)
    parser.add_argument("--rate", type=float, default=100.0, help="odometry rate [Hz]")
    parser.add_argument("--duration", type=float, default=10.0, help="measured time [s]")
    parser.add_argument("--out", type=Path, help="JSON file of the source's samples")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    stop = [False]
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.__setitem__(0, True))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node: Echo | Source = Echo() if args.role == "echo" else Source(args.rate)
    code = 0
    try:
        if isinstance(node, Echo):
            while not stop[0]:
                rclpy.spin_once(node, timeout_sec=0.1)
        else:
            deadline = time.monotonic() + MATCH_TIMEOUT
            while not node.matched and not stop[0] and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.1)
            if not node.matched:
                print("pingpong: the echo never matched", file=sys.stderr)
                code = 1
            else:
                node.running = True
                end = time.monotonic() + args.duration
                while not stop[0] and time.monotonic() < end:
                    rclpy.spin_once(node, timeout_sec=0.05)
                node.running = False
                if args.out is not None:
                    args.out.write_text(json.dumps({
                        "rate_hz": args.rate, "stamps_ns": node.stamps,
                        "received_ns": node.received, "ticks_ns": node.ticks}))
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
