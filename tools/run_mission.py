#!/usr/bin/env python3
"""Fly a qf mission: every node as its own process, recorded to an MCAP bag.

    python tools/run_mission.py --mission missions/paper_scenario.yaml [--duration S] [--bag-dir DIR]

The mission file is validated before anything starts (exit code 2 on a bad
file, with the field named). The script starts the recorder, the ground
stations, and a plant and an agent per quadcopter, waits until the graph is
up, shows progress, applies the mission's scripted faults, and at the end (or
on Ctrl-C) stops every node cleanly, recorder last, so the bag is complete.
It prints a summary computed from the bag and exits 0 when every quadcopter
finished within --tolerance of its slot, 1 otherwise, 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

# A Ctrl-C while the modules below import (seconds on a loaded machine) ends the
# script quietly with 130; once the run starts, StopRequest takes the signals.
from qf_common.bootstrap import exit_quietly_on_stop_signals

exit_quietly_on_stop_signals()

import rclpy  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402

from qf_analysis.summary import render, summarize  # noqa: E402
from qf_bag.errors import BagError  # noqa: E402
from qf_bag.recovery import recover_bag  # noqa: E402
from qf_bringup import processes as proc  # noqa: E402
from qf_bringup.monitor import MissionMonitor  # noqa: E402
from qf_bringup.run import Run, StopRequest  # noqa: E402
from qf_ground_station.planner import MissionError, load_mission  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"expected a number, found {text!r}") from error
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, found {text!r}")
    return value


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--mission", required=True, type=Path, help="mission YAML file")
    parser.add_argument("--duration", type=positive_float,
                        help="stop after this many seconds of mission time (default: the plan, plus settle)")
    parser.add_argument("--bag-dir", type=Path, default=ROOT / "bags", help="where run folders go")
    parser.add_argument("--domain-id", type=int,
                        help="ROS_DOMAIN_ID of the run (default: $ROS_DOMAIN_ID, else a free-looking one)")
    parser.add_argument("--tolerance", type=positive_float, default=1.0,
                        help="final formation error that counts as arrived [m] (default 1.0)")
    parser.add_argument("--settle", type=float, default=3.0,
                        help="seconds to keep flying after the plan is done (default 3)")
    parser.add_argument("--startup-timeout", type=positive_float, default=90.0,
                        help="give up when the graph is not up after this long [s]")
    parser.add_argument("--layout", choices=proc.LAYOUTS, default="per-node",
                        help="how nodes are grouped into processes; node names and topics "
                             "never change (default per-node)")
    parser.add_argument("--executor", choices=("single", "events"), default="single",
                        help="executor of composed processes: rclpy's SingleThreadedExecutor "
                             "or the experimental EventsExecutor (default single)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    return parser.parse_args(argv)


def choose_domain(args: argparse.Namespace) -> int:
    if args.domain_id is not None:
        domain = args.domain_id
    elif os.environ.get("ROS_DOMAIN_ID"):
        domain = int(os.environ["ROS_DOMAIN_ID"])
    else:
        domain = random.Random(os.getpid()).randint(1, 100)
    if not 0 <= domain <= 101:
        raise SystemExit(f"run_mission: ROS_DOMAIN_ID must be 0..101, found {domain}")
    return domain


def recover_unclosed_bag(bag: Path) -> str:
    """Rebuild what a recorder that died left behind (``qf_bag.recovery``); say what came of it."""
    if not bag.exists():
        return "nothing was recorded (it stopped before it opened the bag)"
    try:
        report = recover_bag(bag)
    except BagError as error:
        return f"not recovered ({error})"
    if not report.readable:
        return "nothing readable was recorded"
    return f"recovered {sum(report.message_counts.values())} messages"


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        mission = load_mission(args.mission)
    except (MissionError, OSError) as error:
        print(f"run_mission: {error}", file=sys.stderr)
        return 2
    domain = choose_domain(args)
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    bag = (args.bag_dir / f"{stamp}_{mission.name}").resolve()
    if bag.exists():
        print(f"run_mission: {bag} exists already", file=sys.stderr)
        return 2
    run = Run(mission, args.mission, bag, domain, args.layout, args.executor)
    print(f"qf: mission {mission.name!r} ({len(run.quads)} quadcopters, {mission.duration:.0f} s plan), "
          f"ROS_DOMAIN_ID={domain}; inspect with: ROS_DOMAIN_ID={domain} python tools/qf_topic.py echo "
          f"/formation1/quad1/status", flush=True)
    print(f"qf: recording to {bag}", flush=True)
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    stop = StopRequest()
    stop.install()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    monitor = MissionMonitor(run.quads, list(mission.formation_ids))
    end_time = args.duration if args.duration else mission.duration + args.settle
    result = 1
    try:
        run.start_all()
        started = time.monotonic()
        # the graph is up when every agent and station has reported
        while len(monitor.agents) < len(run.quads) or len(monitor.stations) < len(mission.formation_ids):
            if stop.requested:
                break
            rclpy.spin_once(monitor, timeout_sec=0.1)
            dead = [p.name for p in run.processes if p.popen is not None and p.popen.poll() is not None]
            if dead:
                print(f"run_mission: nodes exited during start-up: {', '.join(dead)} "
                      f"(logs in {run.log_dir})", file=sys.stderr)
                return 1
            if time.monotonic() - started > args.startup_timeout:
                missing = [a for _, a in run.quads if a not in monitor.agents]
                print(f"run_mission: graph not up after {args.startup_timeout:g} s "
                      f"(no status from quads {missing})", file=sys.stderr)
                return 1
        if not stop.requested:
            print(f"qf: graph up after {time.monotonic() - started:.1f} s, flying", flush=True)
        last_line = 0.0
        while not stop.requested:
            rclpy.spin_once(monitor, timeout_sec=0.05)
            clock = run.mission_clock(monitor)
            if clock is not None:
                run.apply_due_faults(monitor, clock)
                if clock >= end_time:
                    result = 0
                    break
            if not args.quiet and time.monotonic() - last_line >= 5.0:
                last_line = time.monotonic()
                print(run.progress_line(monitor, clock), flush=True)
            if time.monotonic() - started > args.startup_timeout + 3 * end_time + 60:
                print("run_mission: the mission clock did not advance as planned; stopping",
                      file=sys.stderr)
                result = 0
                break
    finally:
        if stop.requested:
            print("\nrun_mission: interrupted, stopping every node (recorder last)", file=sys.stderr)
        unclean = run.stop_all()
        monitor.destroy_node()
        rclpy.try_shutdown()
    if unclean:
        print(f"run_mission: nodes that did not end cleanly: {', '.join(unclean)} (logs in {run.log_dir})",
              file=sys.stderr)
    if not (bag / "metadata.yaml").is_file():
        recovered = recover_unclosed_bag(bag)
        print(f"run_mission: the recorder did not close {bag}: {recovered}; see {run.log_dir}",
              file=sys.stderr)
        if not (bag / "metadata.yaml").is_file():
            return stop.exit_code if stop.requested else 1
    shutil.copyfile(args.mission, bag / "mission.yaml")
    summary = summarize(bag)
    (bag / "summary.json").write_text(json.dumps(summary.to_dict(), indent=2, default=float))
    print(render(summary))
    print(f"qf: bag {bag}")
    if stop.requested:
        return stop.exit_code
    arrived = all(q.final_formation_error <= args.tolerance for q in summary.quads)
    if len(summary.quads) < len(run.quads):
        arrived = False
    if result == 0 and not arrived:
        late = [f"quad{q.agent}" for q in summary.quads if q.final_formation_error > args.tolerance]
        print(f"run_mission: not within {args.tolerance:g} m of the slot at the end: {', '.join(late)}",
              file=sys.stderr)
    return 0 if result == 0 and arrived else 1


if __name__ == "__main__":
    sys.exit(main())
