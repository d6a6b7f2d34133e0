#!/usr/bin/env python3
"""Fly a qf mission over several network hosts: Linux network namespaces on one bridge.

    python tools/run_multihost.py --mission missions/paper_scenario.yaml [--duration S] \
        [--hosts per-formation|per-quadcopter|single] [--bag-dir DIR]
        [--discovery multicast|static-peers] [--link-down HOST@AT[+DURATION]]...
        [--clock-offset HOST=SECONDS]... [--clock auto|wall|lockstep] [--layout L]

Every ground station is a host of its own (``gs1``, ``gs2``), the quadcopters are
one host per formation (``f1``, ...) or one per quadcopter (``q1``, ...), and the
recorder and this script are the ``ground`` host (:mod:`qf_bringup.multihost.plan`).
The same nodes as ``run_mission.py`` run, recorded to a bag with the same
summary. ``--link-down gs1@20+8`` pulls host gs1's link at mission time 20 s and
plugs it back at 28 s; ``--clock-offset gs2=-2`` runs gs2's clocks 2 s behind
(wall clock only). Needs root (``ip netns``): without it, exit code 2. Every
namespace is deleted at the end, on Ctrl-C, and by the next run after a crash.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from qf_ros.bootstrap import exit_quietly_on_stop_signals

exit_quietly_on_stop_signals()

from qf_bringup.multihost import netns  # noqa: E402
from qf_bringup.multihost.plan import (  # noqa: E402,E501
    DISCOVERY,
    GROUND,
    HOSTS,
    MultihostRun,
    clock_offset,
    link_fault,
)
from qf_bringup.session import Prepared, fly, prepare, run_parser  # noqa: E402
from qf_core.vocabulary import RunClock  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PROG = "run_multihost"


def main(argv: list[str] | None = None) -> int:
    parser = run_parser(__doc__.split("\n\n")[0], ROOT)
    parser.add_argument("--hosts", choices=HOSTS, default="per-formation",
                        help="a host per formation's quadcopters, or per quadcopter; every "
                             "station and the recorder alone (single: all on one host, the "
                             "baseline) (default per-formation)")
    parser.add_argument("--discovery", choices=DISCOVERY, default="multicast",
                        help="DDS discovery: multicast on the subnet, or unicast to every "
                             "host (ROS_STATIC_PEERS) (default multicast)")
    parser.add_argument("--link-down", type=link_fault, action="append", default=[],
                        metavar="HOST@AT[+DURATION]",
                        help="pull HOST's link at mission time AT [s], back after DURATION")
    parser.add_argument("--clock-offset", type=clock_offset, action="append", default=[],
                        metavar="HOST=SECONDS", help="HOST's clocks run SECONDS ahead")
    # discovery over UDP between namespaces is slower than shared memory on one host:
    # 7 per-quadcopter hosts took 86 s to come up on 2 loaded cores
    parser.set_defaults(layout="per-quadcopter", startup_timeout=240.0)
    args = parser.parse_args(argv)
    refused = netns.permitted()
    if refused is not None:
        print(f"{PROG}: {refused}", file=sys.stderr)
        return 2
    if args.clock_offset and args.clock == RunClock.LOCKSTEP:
        print(f"{PROG}: --clock-offset needs --clock wall (lockstep sim time is one clock "
              "for every host)", file=sys.stderr)
        return 2
    if args.clock_offset and args.clock == RunClock.AUTO:
        print("qf: --clock-offset needs the wall clock: flying --clock wall", flush=True)
        args.clock = RunClock.WALL
    # rclpy must not start before this process enters its ground host (on_ground_host)
    prepared = prepare(args, PROG, measure_messages=False)
    if not isinstance(prepared, Prepared):
        return prepared
    for name in netns.remove_stale():
        print(f"{PROG}: removed {name}, left by an earlier run", flush=True)
    try:
        run = MultihostRun(prepared.mission, args.mission, prepared.bag, prepared.domain,
                           args.layout, args.executor, args.clock, args.hosts, args.discovery,
                           args.link_down, dict(args.clock_offset), args.respawn_limit)
    except ValueError as error:
        print(f"{PROG}: {error}", file=sys.stderr)
        return 2

    def on_ground_host() -> None:  # before rclpy starts a thread: all of them live there
        os.environ.update(run.host_env)
        netns.enter(run.network.hosts[GROUND].netns)

    try:
        run.network.create()
        for host in run.network.hosts.values():
            print(f"qf: host {host.name:<7} {host.address:<11} netns {host.netns}", flush=True)
        return fly(args, run, prepared.domain, PROG, on_ground_host,
                   lambda entries: entries.update(multihost=run.describe()), prepared.clock)
    except netns.NetnsError as error:
        print(f"{PROG}: {error}", file=sys.stderr)
        return 1
    finally:
        for failure in run.network.destroy():
            print(f"{PROG}: {failure}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
