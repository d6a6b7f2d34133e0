#!/usr/bin/env python3
"""Look at a running qf graph without ros2cli.

    python tools/qf_topic.py list [-t]
    python tools/qf_topic.py echo TOPIC [--once] [--field a.b] [--no-arr] [--timeout S]
    python tools/qf_topic.py status

``echo`` prints messages in the YAML form of ``ros2 topic echo`` (``---`` after
each), adapting its QoS to the publishers like ros2cli does. ``status`` is a
live view: one line per quadcopter and per ground station. Set ROS_DOMAIN_ID to
the run's (run_mission.py prints it). On a ROS install, ``ros2 topic echo``
works on the same topics.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from qf_bag.conversions import message_class, subscription_qos
from qf_ros.yaml_echo import message_to_yaml, select_field


def positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"expected seconds, found {text!r}") from error
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected seconds > 0, found {text!r}")
    return value


def wait_for_topic(node: Node, topic: str, timeout: float) -> tuple[str, QoSProfile]:
    deadline = time.monotonic() + timeout
    while True:
        types = dict(node.get_topic_names_and_types())
        publishers = node.get_publishers_info_by_topic(topic)
        if topic in types and publishers:
            return types[topic][0], subscription_qos(publishers)
        if time.monotonic() > deadline:
            known = ", ".join(sorted(types)) or "none"
            raise SystemExit(f"qf_topic: no publisher of {topic} after {timeout:g} s "
                             f"(ROS_DOMAIN_ID right?). Topics seen: {known}")
        rclpy.spin_once(node, timeout_sec=0.1)


def cmd_list(node: Node, args: argparse.Namespace) -> int:
    end = time.monotonic() + args.wait
    while time.monotonic() < end:  # let discovery settle
        rclpy.spin_once(node, timeout_sec=0.1)
    for topic, types in sorted(node.get_topic_names_and_types()):
        print(f"{topic} [{', '.join(types)}]" if args.show_types else topic)
    return 0


def cmd_echo(node: Node, args: argparse.Namespace) -> int:
    msgtype, qos = wait_for_topic(node, args.topic, args.timeout)
    if qos.reliability == ReliabilityPolicy.BEST_EFFORT:
        print(f"# {args.topic}: a publisher offers best effort; subscribing best effort",
              file=sys.stderr)
    if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL:
        print(f"# {args.topic}: publishers are transient local; latched data is shown",
              file=sys.stderr)
    count = 0

    def show(msg: object) -> None:
        nonlocal count
        value = select_field(msg, args.field) if args.field else msg
        sys.stdout.write(message_to_yaml(value, no_arr=args.no_arr))
        sys.stdout.write("---\n")
        sys.stdout.flush()
        count += 1

    node.create_subscription(message_class(msgtype), args.topic, show, qos)
    while not (args.once and count):
        rclpy.spin_once(node, timeout_sec=0.1)
    return 0


def cmd_status(node: Node, args: argparse.Namespace) -> int:
    from qf_interfaces.msg import AgentStatus, GroundStationStatus

    agents: dict[int, AgentStatus] = {}
    stations: dict[int, GroundStationStatus] = {}
    subscribed: set[str] = set()
    last = 0.0

    def on_agent(msg: AgentStatus) -> None:
        agents[int(msg.agent)] = msg

    def on_station(msg: GroundStationStatus) -> None:
        stations[int(msg.formation)] = msg

    while True:
        for topic, types in node.get_topic_names_and_types():
            if topic in subscribed:
                continue
            if types[0] == "qf_interfaces/msg/AgentStatus":
                node.create_subscription(AgentStatus, topic, on_agent, 10)
                subscribed.add(topic)
            elif types[0] == "qf_interfaces/msg/GroundStationStatus":
                node.create_subscription(GroundStationStatus, topic, on_station, 10)
                subscribed.add(topic)
        rclpy.spin_once(node, timeout_sec=0.1)
        if time.monotonic() - last < args.period:
            continue
        last = time.monotonic()
        lines = [time.strftime("%H:%M:%S")]
        for _f, s in sorted(stations.items()):
            lines.append(f"  {s.station:<28s} phase {s.phase:<8s} t={s.mission_time:7.1f} s "
                         f"covering {list(s.covering)} alt {s.commanded_altitude:6.1f} m "
                         f"shape {s.shape or '-'} members {list(s.members)}"
                         f"{' HOLD' if s.altitude_hold else ''}  {s.note}")
        for a, m in sorted(agents.items()):
            e = m.tracking_error
            err = math.sqrt(e.x**2 + e.y**2 + e.z**2)
            distance = m.nearest_neighbour_distance
            nearest = "-" if math.isnan(distance) else f"{distance:.1f} m"
            lines.append(f"  quad{a:<3d} formation {m.formation} {m.scheme:<15s} "
                         f"{m.command_source:<14s} {m.mode:<9s} tracking error {err:6.2f} m  "
                         f"nearest {nearest}")
        print("\n".join(lines), flush=True)
        if args.once and (agents or stations):
            return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="verb", required=True)
    p_list = sub.add_parser("list", help="topics of the graph")
    p_list.add_argument("-t", "--show-types", action="store_true")
    p_list.add_argument("--wait", type=positive, default=1.0, help="discovery time [s]")
    p_echo = sub.add_parser("echo", help="print a topic's messages as YAML")
    p_echo.add_argument("topic")
    p_echo.add_argument("--once", action="store_true", help="print one message and exit")
    p_echo.add_argument("--field", help="print only this field, e.g. pose.pose.position")
    p_echo.add_argument("--no-arr", action="store_true", help="do not print array contents")
    p_echo.add_argument("--timeout", type=positive, default=10.0,
                        help="give up when nobody publishes the topic for this long [s]")
    p_status = sub.add_parser("status", help="live view of agents and ground stations")
    p_status.add_argument("--period", type=positive, default=1.0)
    p_status.add_argument("--once", action="store_true")
    args = parser.parse_args(argv)
    if args.verb == "echo" and not args.topic.startswith("/"):
        args.topic = "/" + args.topic
    rclpy.init()
    node = rclpy.create_node("qf_topic", start_parameter_services=False)
    try:
        return {"list": cmd_list, "echo": cmd_echo, "status": cmd_status}[args.verb](node, args)
    except (KeyboardInterrupt, ExternalShutdownException, BrokenPipeError):
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
