#!/usr/bin/env python3
"""Fly a qf mission: every node as its own process, recorded to an MCAP bag.

    python tools/run_mission.py --mission missions/paper_scenario.yaml [--duration S] \
        [--bag-dir DIR]
        [--clock wall|lockstep] [--max-speed X] [--layout L]

The mission file is validated before anything starts (exit code 2 on a bad
file, with the field named). The script starts the recorder, the ground
stations, and a plant and an agent per quadcopter, waits until the graph is
up, shows progress, applies the mission's scripted faults, and at the end (or
on Ctrl-C) stops every node cleanly, recorder last, so the bag is complete.
It prints a summary computed from the bag and exits 0 when every quadcopter
finished within --tolerance of its slot, 1 otherwise, 130 on Ctrl-C.

``--clock lockstep`` runs the whole graph on sim time stepped by this script
(``/clock``, :mod:`qf_common.lockstep`): trajectories no longer depend on the
machine's load or the process layout, and the run goes as fast as the CPU
allows, or at most ``--max-speed`` times real time.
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
from qf_bringup.crashes import DEFAULT_RESPAWN_LIMIT  # noqa: E402
from qf_bringup.monitor import MissionMonitor  # noqa: E402
from qf_bringup.run import CLOCKS, LockstepClock, Run, StopRequest  # noqa: E402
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
                        help="stop after this many seconds of mission time "
                             "(default: the plan, plus settle)")
    parser.add_argument("--bag-dir", type=Path, default=ROOT / "bags", help="where run folders go")
    parser.add_argument("--domain-id", type=int,
                        help="ROS_DOMAIN_ID of the run "
                             "(default: $ROS_DOMAIN_ID, else a free-looking one)")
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
    parser.add_argument("--clock", choices=CLOCKS, default="wall",
                        help="wall: real time (default, what a field deployment runs); "
                             "lockstep: sim time over /clock, stepped by this script")
    parser.add_argument("--max-speed", type=positive_float,
                        help="lockstep: at most this many times real time (default: as fast "
                             "as the CPU allows)")
    parser.add_argument("--lockstep-timeout", type=positive_float, default=2.0,
                        help="lockstep: a node that does not acknowledge a step within this "
                             "many wall seconds is declared dead (default 2)")
    parser.add_argument("--respawn-limit", type=int, default=DEFAULT_RESPAWN_LIMIT,
                        help="restart a process that dies unexpectedly at most this many "
                             f"times, with a doubling backoff (default {DEFAULT_RESPAWN_LIMIT}; "
                             "0: no respawn)")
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
    if args.max_speed is not None and args.clock != "lockstep":
        print("run_mission: --max-speed needs --clock lockstep", file=sys.stderr)
        return 2
    if args.respawn_limit < 0:
        print("run_mission: --respawn-limit: expected an integer >= 0, found "
              f"{args.respawn_limit}", file=sys.stderr)
        return 2
    run = Run(mission, args.mission, bag, domain, args.layout, args.executor, args.clock,
              args.respawn_limit)
    print(f"qf: mission {mission.name!r} ({len(run.quads)} quadcopters, "
          f"{mission.duration:.0f} s plan), "
          f"ROS_DOMAIN_ID={domain}; inspect with: "
          f"ROS_DOMAIN_ID={domain} python tools/qf_topic.py echo "
          f"/formation1/quad1/status", flush=True)
    print(f"qf: recording to {bag}", flush=True)
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    stop = StopRequest()
    stop.install()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    lockstep = (LockstepClock(run, args.lockstep_timeout, args.max_speed)
                if args.clock == "lockstep" else None)
    monitor = MissionMonitor(run.quads, list(mission.formation_ids),
                             lockstep.barrier if lockstep else None, live_faults=True)
    if lockstep:
        lockstep.monitor = monitor
    end_time = args.duration if args.duration else mission.duration + args.settle
    result = 1
    rtf = float("nan")
    try:
        run.start_all()
        started = time.monotonic()
        # the graph is up when every agent and station has reported (lockstep: when
        # every participant has announced itself and every topic is matched)
        while (lockstep.waiting_for() if lockstep else
               len(monitor.agents) < len(run.quads)
               or len(monitor.stations) < len(mission.formation_ids)):
            if stop.requested:
                break
            monitor.spin_once(0.1)
            dead = [p.name for p in run.processes
                    if p.popen is not None and p.popen.poll() is not None]
            if dead:
                print(f"run_mission: nodes exited during start-up: {', '.join(dead)} "
                      f"(logs in {run.log_dir})", file=sys.stderr)
                return 1
            if time.monotonic() - started > args.startup_timeout:
                missing = ([str(a) for _, a in run.quads if a not in monitor.agents]
                           if lockstep is None else lockstep.waiting_for())
                print(f"run_mission: graph not up after {args.startup_timeout:g} s "
                      f"(waiting for {', '.join(missing[:10])})", file=sys.stderr)
                return 1
        if not stop.requested:
            print(f"qf: graph up after {time.monotonic() - started:.1f} s, flying "
                  f"({args.clock} clock)", flush=True)
        last_line = 0.0
        clock: float | None = None
        first: tuple[float, float] | None = None  # (mission clock, wall) when it started
        while not stop.requested:
            if lockstep is None:
                monitor.spin_once(0.05)
                clock = run.mission_clock(monitor)
            else:
                for line in lockstep.advance():
                    print(line, flush=True)
                clock = run.mission_clock(monitor, lockstep.now)
                if lockstep.now > 3 * end_time + args.startup_timeout + 60:
                    print("run_mission: the mission clock did not start in sim time; stopping",
                          file=sys.stderr)
                    result = 0
                    break
            for line in run.supervise(monitor, time.monotonic()):
                print(line, flush=True)
            run.take_live_faults(monitor, clock)
            if clock is not None:
                first = first or (clock, time.monotonic())
                run.apply_due_faults(monitor, clock)
                if clock >= end_time:
                    result = 0
                    break
            if not args.quiet and time.monotonic() - last_line >= 5.0:
                last_line = time.monotonic()
                print(run.progress_line(monitor, clock, lockstep), flush=True)
            if lockstep is None and (time.monotonic() - started
                                     > args.startup_timeout + 3 * end_time + 60):
                print("run_mission: the mission clock did not advance as planned; stopping",
                      file=sys.stderr)
                result = 0
                break
        if lockstep is not None:
            rtf = lockstep.real_time_factor
        elif first is not None and clock is not None and time.monotonic() > first[1]:
            rtf = (clock - first[0]) / (time.monotonic() - first[1])
    finally:
        if stop.requested:
            print("\nrun_mission: interrupted, stopping every node (recorder last)",
                  file=sys.stderr)
        unclean = run.stop_all()
        monitor.destroy_node()
        rclpy.try_shutdown()
    if unclean:
        print(f"run_mission: nodes that did not end cleanly: {', '.join(unclean)} "
              f"(logs in {run.log_dir})",
              file=sys.stderr)
    if not (bag / "metadata.yaml").is_file():
        recovered = recover_unclosed_bag(bag)
        print(f"run_mission: the recorder did not close {bag}: {recovered}; see {run.log_dir}",
              file=sys.stderr)
        if not (bag / "metadata.yaml").is_file():
            return stop.exit_code if stop.requested else 1
    shutil.copyfile(args.mission, bag / "mission.yaml")
    summary = summarize(bag)
    summary.clock, summary.layout, summary.real_time_factor = args.clock, args.layout, rtf
    (bag / "summary.json").write_text(json.dumps(summary.to_dict(), indent=2, default=float))
    print(render(summary))
    print(f"qf: bag {bag}")
    if stop.requested:
        return stop.exit_code
    lost = run.lost_quads  # killed for good: they cannot arrive, and say so
    if lost:
        print(f"run_mission: lost to kills (not counted as arrivals): "
              f"{', '.join(f'quad{a}' for a in sorted(lost))}", file=sys.stderr)
    late = [f"quad{q.agent}" for q in summary.quads
            if q.final_formation_error > args.tolerance and q.agent not in lost]
    arrived = not late and len(summary.quads) >= len(run.quads)
    if result == 0 and not arrived:
        print(f"run_mission: not within {args.tolerance:g} m of the slot at the end: "
              f"{', '.join(late)}",
              file=sys.stderr)
    return 0 if result == 0 and arrived else 1


if __name__ == "__main__":
    sys.exit(main())
