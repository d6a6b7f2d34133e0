#!/usr/bin/env python3
"""Reshape a running formation, take a quadcopter in, or release one.

    python tools/qf_fleet.py reshape --formation F --shape triangle|parallelogram|line|polygon|grid
                             --spacing M --duration S
    python tools/qf_fleet.py reshape --formation F --offsets X Y Z [X Y Z ...] --duration S
    python tools/qf_fleet.py add-quad --formation F --id N [--offset X Y Z]
    python tools/qf_fleet.py remove-quad N
    python tools/qf_fleet.py hold --formation F   # the virtual leader stops where it is
    python tools/qf_fleet.py land-quad N          # quadN leaves its formation and lands
    python tools/qf_fleet.py land-all             # every station lands its formation now

``reshape`` calls ``/formation{F}/ground_station/reconfigure``; the station's
planner checks the transition and answers accepted or the reason (the check,
the pair of agents, the time). ``add-quad`` has ``run_mission.py`` start the
agent and the plant of quadcopter N on the ground below its slot (the run's
keys and clock), then the station takes it in with a join leg; ``remove-quad``
lands it and the station drops it. ``hold``, ``land-quad`` and ``land-all`` call
``/formation{F}/ground_station/hold``, ``/formation{F}/quad{N}/agent/land`` and
``/qf/land_all`` (``std_srvs/srv/Trigger``). Exit codes: 0 accepted, 1 refused, 2 bad
input or no running mission. Use the run's ROS_DOMAIN_ID. On a ROS install,
``ros2 service call /formation1/ground_station/reconfigure
qf_interfaces/srv/Reconfigure "{shape: triangle, spacing: 20.0, duration: 8.0}"``
makes the same call.
"""

from __future__ import annotations

import argparse
import sys

import rclpy
from rclpy.executors import SingleThreadedExecutor

from qf_bringup import fleet
from qf_core.names import LAND_ALL_SERVICE, agent_land_service, hold_service
from qf_mission.reshape import NAMED_SHAPES

TIMEOUT = 30.0  # [s] for discovery and each answer (discovery is slow on a loaded host)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="verb", required=True)
    p_reshape = sub.add_parser("reshape", help="fly the formation into a new shape")
    p_reshape.add_argument("--formation", type=int, required=True)
    group = p_reshape.add_mutually_exclusive_group(required=True)
    group.add_argument("--shape", choices=[str(s) for s in NAMED_SHAPES])
    group.add_argument("--offsets", type=float, nargs="+", metavar="X_Y_Z",
                       help="x y z per agent, in the formation's agent order [m]")
    p_reshape.add_argument("--spacing", type=float, default=0.0, help="of a named shape [m]")
    p_reshape.add_argument("--duration", type=float, required=True, help="of the transition [s]")
    p_add = sub.add_parser("add-quad", help="start a quadcopter and take it into a formation")
    p_add.add_argument("--formation", type=int, required=True)
    p_add.add_argument("--id", type=int, required=True, dest="agent")
    p_add.add_argument("--offset", type=float, nargs=3, metavar=("X", "Y", "Z"))
    p_remove = sub.add_parser("remove-quad", help="land a quadcopter and drop it")
    p_remove.add_argument("agent", type=int, metavar="N")
    sub.add_parser("hold", help="hold a formation where it is").add_argument(
        "--formation", type=int, required=True)
    sub.add_parser("land-quad", help="one quadcopter leaves and lands").add_argument(
        "agent", type=int, metavar="N")
    sub.add_parser("land-all", help="every station lands its formation now")
    parser.add_argument("--timeout", type=float, default=TIMEOUT, help="[s]")
    args = parser.parse_args(argv)
    if args.verb == "reshape" and args.shape and args.spacing <= 0.0:
        parser.error("reshape --shape needs --spacing > 0 [m]")
    rclpy.init()
    node = rclpy.create_node("qf_fleet", start_parameter_services=False)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        if args.verb == "reshape":
            request = fleet.reconfigure_request(args.shape or "", args.spacing, args.duration,
                                                args.offsets or [])
            accepted, reason = fleet.reshape(node, args.formation, request, args.timeout)
        elif args.verb == "hold":
            accepted, reason = fleet.trigger(node, hold_service(args.formation), args.timeout)
        elif args.verb == "land-all":
            accepted, reason = fleet.trigger(node, LAND_ALL_SERVICE, args.timeout)
        elif args.verb == "land-quad":
            formation = fleet.formation_of(node, args.agent, args.timeout)
            accepted, reason = fleet.trigger(node, agent_land_service(formation, args.agent),
                                             args.timeout)
        elif args.verb == "add-quad":
            accepted, reason = fleet.add_quad(node, args.formation, args.agent, args.offset,
                                              args.timeout)
        else:
            formation = fleet.formation_of(node, args.agent, args.timeout)
            accepted, reason = fleet.remove_quad(node, formation, args.agent, args.timeout)
    except fleet.FleetError as error:
        print(f"qf_fleet: {error}", file=sys.stderr)
        return 2
    finally:
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    print(f"{'accepted' if accepted else 'refused'}: {reason}")
    return 0 if accepted else 1


if __name__ == "__main__":
    sys.exit(main())
