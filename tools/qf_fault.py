#!/usr/bin/env python3
"""Inject faults into a running qf mission, on the real message path.

    python tools/qf_fault.py cut-uplink AGENT        # every station stops sending to quadAGENT
    python tools/qf_fault.py restore-uplink AGENT
    python tools/qf_fault.py cut-relay FROM TO        # quadTO's link drops quadFROM's relays
    python tools/qf_fault.py restore-relay FROM TO
    python tools/qf_fault.py show                     # the cuts in force
    python tools/qf_fault.py kill agent|plant N [--restart-after S]   # quadN's node
    python tools/qf_fault.py kill station F [--restart-after S]
    python tools/qf_fault.py kill recorder [--restart-after S]    # next split on restart

It sets the ``cut_uplinks`` parameter of every ground station and the
``cut_relays_from`` parameter of the receiving agent through their parameter
services (``ros2 param set`` does the same on a ROS install). ``kill`` asks
``run_mission`` (on ``/qf/fault_request``) to kill -9 the process of that node, as a
mission's ``kill`` fault does (in a composed layout with every node of the process),
and to start it again ``--restart-after`` seconds of mission time later; it prints
the run's answer. Use the run's ROS_DOMAIN_ID.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import uuid

import rclpy
from rcl_interfaces.srv import GetParameters
from std_msgs.msg import String

from qf_bringup.monitor import MissionMonitor
from qf_core.names import FAULT_REQUEST_TOPIC, FAULT_RESULT_TOPIC
from qf_core.vocabulary import KillTarget
from qf_ros.qos import COMMAND_QOS

DISCOVERY_TIMEOUT = 15.0  # [s] to find the nodes of the graph (discovery is slow on a loaded host)
SETTLE_ROUNDS = 5  # spins after the first station is seen, for the rest of the graph


def node_names(node: MissionMonitor, timeout: float) -> list[str]:
    """Node names of the graph, once a ground station shows up (or ``timeout`` passed)."""
    end = time.monotonic() + timeout
    names: list[str] = []
    while time.monotonic() < end:
        node.spin_once(0.1)
        names = sorted(f"{ns.rstrip('/')}/{name}" for name,
                       ns in node.get_node_names_and_namespaces())
        if any(n.endswith("/ground_station") for n in names):
            # one more round so the agents are listed too
            for _ in range(SETTLE_ROUNDS):
                node.spin_once(0.1)
            return sorted(f"{ns.rstrip('/')}/{name}" for name,
                          ns in node.get_node_names_and_namespaces())
    return names


def get_int_array(node: MissionMonitor, target: str, name: str) -> list[int]:
    client = node.create_client(GetParameters, f"{target}/get_parameters")
    try:
        if not client.wait_for_service(timeout_sec=2.0):
            raise SystemExit(f"qf_fault: {target} has no parameter service")
        future = client.call_async(GetParameters.Request(names=[name]))
        deadline = time.monotonic() + 2.0  # the monitor spins on its own executor
        while not future.done() and time.monotonic() < deadline:
            node.spin_once(0.05)
        if not future.done():
            raise SystemExit(f"qf_fault: {target} did not answer")
        return [v for v in future.result().values[0].integer_array_value if v > 0]
    finally:
        node.destroy_client(client)


def kill(node: MissionMonitor, fault: dict[str, object]) -> int:
    """Ask run_mission for a kill and print its answer: 0 applied, 1 refused, 2 no answer."""
    request_id = uuid.uuid4().hex
    answers: list[dict[str, object]] = []

    def on_result(msg: String) -> None:
        answers.append(json.loads(msg.data))

    node.create_subscription(String, FAULT_RESULT_TOPIC, on_result, COMMAND_QOS)
    pub = node.create_publisher(String, FAULT_REQUEST_TOPIC, COMMAND_QOS)
    end = time.monotonic() + DISCOVERY_TIMEOUT
    sent = 0.0
    while time.monotonic() < end:
        mine = [a for a in answers if a.get("id") == request_id]
        if mine:
            print(f"qf_fault: {'applied' if mine[0]['ok'] else 'refused'}: {mine[0]['line']}")
            return 0 if mine[0]["ok"] else 1
        if pub.get_subscription_count() and time.monotonic() - sent > 1.0:
            pub.publish(String(data=json.dumps({"id": request_id, "fault": fault})))
            sent = time.monotonic()
        node.spin_once(0.1)
    print("qf_fault: no run_mission answered (ROS_DOMAIN_ID right? is it flying?)",
          file=sys.stderr)
    return 2


def kill_fault(parser: argparse.ArgumentParser, args: argparse.Namespace) -> dict[str, object]:
    """The fault mapping of ``kill TARGET [N] [--restart-after S]``, as in a mission file."""
    fault: dict[str, object] = {"kind": "kill", "target": args.target}
    if args.target == KillTarget.RECORDER:
        if args.number is not None:
            parser.error("kill recorder: takes no number")
    elif args.number is None:
        parser.error(f"kill {args.target}: expected its "
                     f"{'formation' if args.target == KillTarget.STATION else 'quadcopter'} "
                     "number")
    else:
        fault["formation" if args.target == KillTarget.STATION else "agent"] = args.number
    if args.restart_after is not None:
        fault["restart_after"] = args.restart_after
    return fault


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="verb", required=True)
    for verb in ("cut-uplink", "restore-uplink"):
        sub.add_parser(verb).add_argument("agent", type=int)
    for verb in ("cut-relay", "restore-relay"):
        p = sub.add_parser(verb)
        p.add_argument("source", type=int, metavar="FROM")
        p.add_argument("target", type=int, metavar="TO")
    sub.add_parser("show")
    p = sub.add_parser("kill", help="kill -9 a node's process in the run (run_mission does)")
    p.add_argument("target", choices=[str(t) for t in KillTarget])
    p.add_argument("number", type=int, nargs="?", help="quadcopter (agent, plant) or formation")
    p.add_argument("--restart-after", type=float, metavar="S",
                   help="start it again after S seconds of mission time (default: stays dead)")
    args = parser.parse_args(argv)
    fault = kill_fault(parser, args) if args.verb == "kill" else {}
    rclpy.init()
    node = MissionMonitor([], [])
    try:
        if args.verb == "kill":
            return kill(node, fault)
        names = node_names(node, DISCOVERY_TIMEOUT)
        stations = [n for n in names if n.endswith("/ground_station")]
        if not stations:
            print("qf_fault: no ground station in this domain (ROS_DOMAIN_ID right?)",
                  file=sys.stderr)
            return 2
        if args.verb == "show":
            for station in stations:
                print(f"{station}: cut_uplinks {get_int_array(node, station, 'cut_uplinks')}")
            for agent in (n for n in names if n.endswith("/agent")):
                print(f"{agent}: cut_relays_from {get_int_array(node, agent, 'cut_relays_from')}")
            return 0
        if args.verb.endswith("uplink"):
            for station in stations:
                cut = set(get_int_array(node, station, "cut_uplinks"))
                (cut.add if args.verb == "cut-uplink" else cut.discard)(args.agent)
                error = node.set_parameter(station, "cut_uplinks", sorted(cut) or [0])
                print(f"{station}: {error or f'cut_uplinks {sorted(cut)}'}")
            return 0
        target = next((n for n in names if n.endswith(f"/quad{args.target}/agent")), None)
        if target is None:
            print(f"qf_fault: no agent of quad{args.target} in this domain", file=sys.stderr)
            return 2
        cut = set(get_int_array(node, target, "cut_relays_from"))
        (cut.add if args.verb == "cut-relay" else cut.discard)(args.source)
        error = node.set_parameter(target, "cut_relays_from", sorted(cut) or [0])
        print(f"{target}: {error or f'cut_relays_from {sorted(cut)}'}")
        return 1 if error else 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
