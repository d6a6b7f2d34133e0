"""The flight of one run, shared by ``tools/run_mission.py`` and ``tools/run_multihost.py``.

:func:`add_run_arguments` declares the options both take; :func:`fly` starts the
run's processes, waits until the graph is up, flies (wall clock or lockstep),
applies the scripted faults, stops every node (the recorder last) and writes
``summary.json`` next to the bag. The entry scripts only build the :class:`Run`
(one host, or several network hosts: :mod:`qf_bringup.multihost.plan`).

:func:`prepare` also settles the clock: ``--clock auto`` (the default) measures the
machine first (:mod:`qf_bringup.calibration`) and flies ``wall`` where it holds the
mission's rates, else ``lockstep`` (:mod:`qf_bringup.clock_choice`), and says which and
why; a forced ``--clock wall`` is measured too, and warned about when it cannot hold.

A full disk (:mod:`qf_bringup.full_disk`): refused at the start (exit 2) without room
to record; filled during the run, the bag is kept readable as far as it got, the
run says so and exits :data:`~qf_bag.errors.DISK_FULL_EXIT` when the flight went well.

The end: ``--duration`` when given; else with ``--script FILE`` (:mod:`qf_bringup.script`)
when the script exits, whose exit code is then the run's; else the plan's end and
``--settle``. A mission flown by goals (``plan: interactive``, its duration infinite)
without either runs until Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import shutil
import sys
import time
from collections.abc import Callable, Collection
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import rclpy
from rclpy.signals import SignalHandlerOptions

from qf_agent.settings import AgentSettings
from qf_analysis.summary import QuadSummary, RunSummary, render, summarize
from qf_bag.errors import BagError, is_disk_full
from qf_bag.join import join_bag, join_pending, keep_unjoined
from qf_bag.recording import RecorderSettings
from qf_bag.recovery import SplitStatus, recover_bag
from qf_core.vocabulary import AgentMode, CommandSource, RunClock
from qf_lockstep.clock import LockstepClock, LockstepClockNode
from qf_mission import Mission, MissionError, load_mission
from qf_ros.run_executor import RunExecutor

from . import calibration, full_disk
from . import processes as proc
from .clock_choice import ClockChoice, FleetLoad, choose_clock, wall_warning
from .container import EXECUTORS
from .crashes import DEFAULT_RESPAWN_LIMIT
from .land_all import offer_land_all
from .membership import StartQuadService
from .monitor import MissionMonitor
from .progress import progress_line
from .run import CLOCKS, Run, StopRequest
from .script import Script, script_problem

STARTUP_CHECK_PERIOD = 0.5  # [s] between two looks at the graph while it comes up


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"expected a number, found {text!r}") from error
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, found {text!r}")
    return value


def run_parser(description: str, root: Path) -> argparse.ArgumentParser:
    """The options of a run; the entry script adds its own. Bags go under ``root/bags``."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--mission", required=True, type=Path, help="mission YAML file")
    parser.add_argument("--duration", type=positive_float,
                        help="stop after this many seconds of mission time "
                             "(default: the plan, plus settle)")
    parser.add_argument("--bag-dir", type=Path, default=root / "bags", help="where run folders go")
    parser.add_argument("--domain-id", type=int,
                        help="ROS_DOMAIN_ID of the run "
                             "(default: $ROS_DOMAIN_ID, else a free-looking one)")
    parser.add_argument("--tolerance", type=positive_float, default=1.0,
                        help="final formation error that counts as arrived [m] (default 1.0)")
    parser.add_argument("--settle", type=float, default=3.0,
                        help="seconds to keep flying after the plan is done (default 3)")
    parser.add_argument("--startup-timeout", type=positive_float,
                        help="give up when the graph is not up after this long [s] (default "
                             "60 + 2 per quadcopter: discovery grows with the fleet)")
    parser.add_argument("--layout", choices=(proc.AUTO_LAYOUT, *proc.LAYOUTS),
                        default=proc.AUTO_LAYOUT,
                        help="how nodes are grouped into processes; node names and topics "
                             "never change (default auto: "
                             + ", ".join(f"{layout} on the {clock} clock"
                                         for clock, layout in proc.DEFAULT_LAYOUTS.items())
                             + ", the measured best)")
    parser.add_argument("--executor", choices=EXECUTORS, default="lean",
                        help="executor of composed processes: lean (rclpy's single-threaded "
                             "order without its per-wake overhead, default), rclpy's "
                             "SingleThreadedExecutor, or the experimental EventsExecutor")
    parser.add_argument("--clock", choices=CLOCKS, default=RunClock.AUTO,
                        help="auto (default): measure this machine first and fly wall where "
                             "it holds the mission's control rates, else lockstep, saying "
                             "which and why; wall: real time (what a field deployment runs); "
                             "lockstep: sim time over /clock, stepped by this script")
    parser.add_argument("--max-speed", type=positive_float,
                        help="lockstep: at most this many times real time (default: as fast "
                             "as the CPU allows)")
    parser.add_argument("--lockstep-timeout", type=positive_float, default=2.0,
                        help="lockstep: a live node that does not acknowledge a step within "
                             "this many wall seconds, and 50 typical steps of the run, is "
                             "declared dead; one whose process exited at once (default 2)")
    parser.add_argument("--respawn-limit", type=int, default=DEFAULT_RESPAWN_LIMIT,
                        help="restart a process that dies unexpectedly at most this many "
                             f"times, with a doubling backoff (default {DEFAULT_RESPAWN_LIMIT}; "
                             "0: no respawn)")
    parser.add_argument("--script", type=Path, metavar="FILE",
                        help="once the graph is up, run python FILE against the run "
                             "(qf_client; QF_CLOCK says the clock); the run ends when it "
                             "exits, with its exit code")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    return parser


def choose_domain(args: argparse.Namespace, prog: str) -> int:
    if args.domain_id is not None:
        domain = args.domain_id
    elif os.environ.get("ROS_DOMAIN_ID"):
        domain = int(os.environ["ROS_DOMAIN_ID"])
    else:
        domain = random.Random(os.getpid()).randint(1, 100)
    if not 0 <= domain <= 101:
        raise SystemExit(f"{prog}: ROS_DOMAIN_ID must be 0..101, found {domain}")
    return domain


@dataclass(frozen=True)
class BagNote:
    """What the end of a run did to its bag, in one line; whether the disk was full."""

    line: str
    disk_full: bool = False


def recover_unclosed_bag(bag: Path) -> BagNote:
    """Rebuild what a recorder that died left behind (``qf_bag.recovery``); say what came of it."""
    if not bag.exists():
        return BagNote("nothing was recorded (it stopped before it opened the bag)")
    try:
        report = recover_bag(bag)
    except Exception as error:  # a line about the bag, never a traceback
        return BagNote(f"not recovered ({_failure(error)})", is_disk_full(error))
    if not report.readable:
        return BagNote("nothing readable was recorded")
    return BagNote(f"recovered {sum(report.message_counts.values())} messages")


def join_produced(bag: Path) -> BagNote | None:
    """Join the parts the composed processes recorded into the bag (:func:`qf_bag.join.join_bag`);
    without room for that, keep them as splits of the bag (:func:`qf_bag.join.keep_unjoined`).

    :return: None when all went as it should (nothing to join, or joined with nothing
        to say), else one line on what was repaired or what failed; never a traceback.
    """
    if not bag.is_dir() or not join_pending(bag):
        return None
    try:
        report = join_bag(bag)
    except Exception as error:  # a line about the bag, never a traceback
        if is_disk_full(error):
            return BagNote(_keep_unjoined(bag, error), disk_full=True)
        return BagNote(f"{bag}: the parts its processes recorded were not joined "
                       f"({_failure(error)}); they are kept in {bag / 'parts'}: "
                       f"python tools/recover_bag.py {bag} joins them")
    if not report.readable:  # stopped before anything was written (the words of recovery)
        return BagNote(f"{bag}: nothing readable was recorded in the parts its processes began")
    notes = [f"{r.file.name} was cut short ({r.reason}): rebuilt"
             for r in report.recovery if r.status is not SplitStatus.COMPLETE]
    if report.chunks_rewritten:
        notes.append(f"{report.chunks_rewritten} chunks renumbered")
    return BagNote(f"{bag}: joined its parts; {'; '.join(notes)}") if notes else None


def _keep_unjoined(bag: Path, why: Exception) -> str:
    """No room to join: the bag's complete files made its splits; what came of it."""
    try:
        report = keep_unjoined(bag)
    except Exception as error:  # a line about the bag, never a traceback
        return (f"{bag}: not joined ({_failure(why)}), and not listed either "
                f"({_failure(error)}); python tools/recover_bag.py {bag} on a disk with room")
    waiting = [r.file.name for r in report.recovery if r.status is SplitStatus.UNREADABLE]
    left = f"; left in parts/, unreadable here: {', '.join(waiting)}" if waiting else ""
    return (f"{bag}: not joined ({_failure(why)}); its files are kept as "
            f"{len(list(bag.glob('*.mcap')))} splits of the bag, read as one{left}")


@dataclass
class Prepared:
    """A mission checked, its clock chosen and its bag folder named, before anything starts."""

    mission: Mission
    bag: Path
    domain: int
    clock: ClockChoice | None = None


def choose_run_clock(args: argparse.Namespace, mission: Mission, domain: int, prog: str,
                     measure_messages: bool = True) -> ClockChoice:
    """The clock for ``--clock`` (module docstring); prints the choice of ``auto`` and the
    warning for a ``wall`` the machine cannot hold.

    ``lockstep`` is not measured; ``auto`` with ``--max-speed`` is lockstep (a cap on sim
    time); a measurement that fails makes ``auto`` lockstep, saying why.

    :param measure_messages: time rclpy messages here (:func:`calibration.measure`).
    """
    requested = RunClock(args.clock)
    if requested == RunClock.LOCKSTEP:
        return choose_clock(requested, None, None)
    if requested == RunClock.AUTO and args.max_speed is not None:
        choice = ClockChoice(requested, RunClock.LOCKSTEP, "lockstep: --max-speed caps sim time")
    else:
        load = FleetLoad(sum(len(f.agents) for f in mission.formations),
                         AgentSettings().control_rate,
                         proc.resolve_layout(args.layout, RunClock.WALL))
        try:
            figures = calibration.measure(mission, domain, measure_messages)
            choice = choose_clock(requested, figures, load)
        except Exception as error:  # the run goes on: say why it was not measured
            fallback = RunClock.LOCKSTEP if requested == RunClock.AUTO else requested
            choice = ClockChoice(requested, fallback, f"{fallback}: the machine could not be "
                                 f"measured ({type(error).__name__}: {error})")
    if requested == RunClock.AUTO:
        print(f"qf: clock auto -> {choice.reason}", flush=True)
    warning = wall_warning(choice)
    if warning is not None:
        print(f"{prog}: {warning}", file=sys.stderr, flush=True)
    return choice


def prepare(args: argparse.Namespace, prog: str,
            measure_messages: bool = True) -> Prepared | int:
    """Load and check the mission, choose the clock (``args.clock`` is then ``wall`` or
    ``lockstep``), name the bag; the exit code 2 (said why) when refused.

    :param measure_messages: False where no rclpy may start before the run
        (:func:`choose_run_clock`).
    """
    try:
        mission = load_mission(args.mission)
    except (MissionError, OSError) as error:
        print(f"{prog}: {error}", file=sys.stderr)
        return 2
    problem = script_problem(args.script) if args.script is not None else None
    if problem is not None:
        print(f"{prog}: {problem}", file=sys.stderr)
        return 2
    domain = choose_domain(args, prog)
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    bag = (args.bag_dir / f"{stamp}_{mission.name}").resolve()
    if bag.exists():
        print(f"{prog}: {bag} exists already", file=sys.stderr)
        return 2
    no_room = full_disk.room_to_record(args.bag_dir, 1 + len(mission.formations))
    if no_room is not None:  # the recorder and a part per formation's process
        print(f"{prog}: {no_room}", file=sys.stderr)
        return 2
    if args.max_speed is not None and args.clock == RunClock.WALL:
        print(f"{prog}: --max-speed needs --clock lockstep", file=sys.stderr)
        return 2
    if args.respawn_limit < 0:
        print(f"{prog}: --respawn-limit: expected an integer >= 0, found "
              f"{args.respawn_limit}", file=sys.stderr)
        return 2
    choice = choose_run_clock(args, mission, domain, prog, measure_messages)
    args.clock = str(choice.clock)
    args.layout = proc.resolve_layout(args.layout, args.clock)
    if args.startup_timeout is None:
        args.startup_timeout = 60.0 + 2.0 * sum(len(f.agents) for f in mission.formations)
    return Prepared(mission, bag, domain, choice)


@dataclass
class Flight:
    """What flying a run takes in the entry script: the run, this script's nodes, the end.

    :ivar executor: spins :attr:`monitor` and, in lockstep, the clock's node.
    :ivar lockstep: the run's clock in lockstep; None on the wall clock.
    :ivar script: the ``--script`` that ends the run, or None.
    :ivar end_time: when the run ends [s; mission time] (:func:`run_end`).
    """

    args: argparse.Namespace
    run: Run
    prog: str
    stop: StopRequest
    executor: RunExecutor
    monitor: MissionMonitor
    lockstep: LockstepClock | None
    script: Script | None
    end_time: float


@dataclass(frozen=True)
class FlightEnd:
    """How the flight loop ended.

    :ivar flown: it reached its planned end (or the script's), not stopped or given up on.
    :ivar real_time_factor: mission seconds per wall second while it flew (NaN: unknown).
    """

    flown: bool
    real_time_factor: float = float("nan")


def fly(args: argparse.Namespace, run: Run, domain: int, prog: str,
        before_init: Callable[[], None] | None = None,
        on_summary: Callable[[dict[str, Any]], None] | None = None,
        clock_choice: ClockChoice | None = None) -> int:
    """Fly ``run`` to its end or a stop signal; write ``summary.json``; return the exit code.

    Starts the nodes, waits for the graph (:func:`wait_for_graph`), flies
    (:func:`fly_to_end`), stops every node, whatever happened (:func:`stop_nodes`),
    then judges the run (:func:`finish`).

    :param before_init: called just before rclpy is initialised (e.g. to move this
        process onto the run's ground host, :func:`qf_bringup.multihost.netns.enter`).
    :param on_summary: may add entries to the summary before it is written.
    :param clock_choice: how the clock was chosen (:attr:`Prepared.clock`), for the summary.
    :return: 0 when every quadcopter ended within ``--tolerance`` of its slot or landed
        on a station's command, 1 otherwise, 128 + the signal on a stop signal. With
        ``--script`` (:mod:`.script`) the run ends when the script exits, and its exit
        code is the script's (1 when ``--duration`` ended the run first).
    """
    mission = run.mission
    plan = "flown by goals" if math.isinf(mission.duration) else f"{mission.duration:.0f} s plan"
    print(f"qf: mission {mission.name!r} ({len(run.quads)} quadcopters, "
          f"{plan}, {args.clock} clock, layout {args.layout}), "
          f"ROS_DOMAIN_ID={domain}; inspect with: "
          f"ROS_DOMAIN_ID={domain} python tools/qf_topic.py echo "
          f"/formation1/quad1/status", flush=True)
    print(f"qf: recording to {run.bag}", flush=True)
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    stop = StopRequest()
    stop.install()
    if before_init is not None:
        before_init()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    flight = _flight(args, run, prog, stop)
    try:
        run.start_all()
        started = time.monotonic()
        failed = wait_for_graph(flight, started, domain)
        if failed is not None:
            return failed
        end = fly_to_end(flight, started)
    finally:
        unclean = stop_nodes(flight)
    return finish(flight, end, unclean, on_summary, clock_choice)


def _flight(args: argparse.Namespace, run: Run, prog: str, stop: StopRequest) -> Flight:
    """This script's nodes for ``run``: the monitor, in lockstep the clock's node, the
    services (start_quad, land_all); and the script and end of the run."""
    lockstep = (LockstepClock(run, args.lockstep_timeout,
                              RecorderSettings().exclude_topics, args.max_speed)
                if args.clock == "lockstep" else None)
    executor = RunExecutor()
    monitor = MissionMonitor(run.quads, list(run.mission.formation_ids), live_faults=True)
    executor.add(monitor)
    if lockstep:
        clock_node = LockstepClockNode(lockstep.barrier, monitor.events)
        executor.add(clock_node)
        lockstep.attach(clock_node, executor, lambda: stop.requested)
    StartQuadService(monitor, lambda request: run.start_quad(
        request, lockstep.barrier if lockstep else None))
    offer_land_all(monitor)
    script = Script(args.script) if args.script is not None else None
    end_time = run_end(args.duration, run.mission.duration + args.settle, script is not None)
    return Flight(args, run, prog, stop, executor, monitor, lockstep, script, end_time)


def wait_for_graph(flight: Flight, started: float, domain: int) -> int | None:
    """Wait until the graph is up: every agent and station has reported (lockstep: every
    participant has announced itself and every topic is matched); then say so and
    start the script.

    :param started: when the processes were started [s; monotonic wall clock].
    :return: None when it is up, or a stop was requested; 1 when a node exited or
        the graph was not up after ``--startup-timeout`` (said why).
    """
    args, run, prog, monitor, lockstep = (flight.args, flight.run, flight.prog,
                                          flight.monitor, flight.lockstep)
    run.graph_up_after = None
    checked = 0.0
    while True:
        if time.monotonic() - checked >= STARTUP_CHECK_PERIOD:  # graph queries are dear
            checked = time.monotonic()
            if not (lockstep.waiting_for() if lockstep else
                    len(monitor.agents) < len(run.quads)
                    or len(monitor.stations) < len(run.mission.formation_ids)):
                break
        if flight.stop.requested:
            break
        flight.executor.drain(0.1)
        dead = [p.name for p in run.processes
                if p.popen is not None and p.popen.poll() is not None]
        if dead:
            print(f"{prog}: nodes exited during start-up: {', '.join(dead)} "
                  f"(logs in {run.log_dir})", file=sys.stderr)
            return 1
        if time.monotonic() - started > args.startup_timeout:
            missing = ([str(a) for _, a in run.quads if a not in monitor.agents]
                       if lockstep is None else lockstep.waiting_for())
            print(f"{prog}: graph not up after {args.startup_timeout:g} s "
                  f"(waiting for {', '.join(missing[:10])})", file=sys.stderr)
            return 1
    if not flight.stop.requested:
        run.graph_up_after = time.monotonic() - started
        print(f"qf: graph up after {time.monotonic() - started:.1f} s, flying "
              f"({args.clock} clock)", flush=True)
        if flight.script is not None:
            print(f"qf: running {args.script}; the run ends when it exits", flush=True)
            flight.script.start(run.env, args.clock)
        elif math.isinf(flight.end_time):
            print(f"qf: flown by goals, until Ctrl-C: send them with a script "
                  f"(run_mission.py --script FILE, see examples/) or qf_client with "
                  f"ROS_DOMAIN_ID={domain}", flush=True)
    return None


MARGIN_TO_LAND = 5.0  # [s; wall] beyond the hold and the descent of the highest one


class OverrunLanding:
    """At the plan's end, an agent in overrun may still be in the air: it holds, then
    lands (:mod:`qf_agent.rate_guard`). The run waits for it to land, so it does not
    end with a quadcopter hanging where its rate failed, for at most the hold
    (``overrun_land_timeout``), the descent of the highest at ``landing_rate`` and
    :data:`MARGIN_TO_LAND`, measured from when the plan ended (wall clock: an
    overrun happens only there)."""

    def __init__(self, prog: str) -> None:
        self.prog = prog
        self.until: float | None = None

    def waits(self, airborne: dict[int, float]) -> bool:
        """Whether the run goes on, with ``airborne`` the agents in overrun in the air
        (agent -> height [m])."""
        if not airborne:
            return False
        now = time.monotonic()
        if self.until is None:
            agent = AgentSettings()
            self.until = now + (agent.overrun_land_timeout + max(airborne.values())
                                / agent.landing_rate + MARGIN_TO_LAND)
            names = ", ".join(f"quad{a}" for a in sorted(airborne))
            print(f"{self.prog}: the plan is over; {names} in overrun, landing: the run "
                  f"waits up to {self.until - now:.0f} s for them to land", flush=True)
        return now < self.until


def fly_to_end(flight: Flight, started: float) -> FlightEnd:
    """The flight loop: step the clock (lockstep) or listen (wall), respawn what died,
    apply the faults, print the progress line, until the end, the script's exit, a
    stop, or a mission clock that does not advance.

    :param started: when the processes were started [s; monotonic wall clock].
    """
    args, run, prog, monitor, lockstep, script = (flight.args, flight.run, flight.prog,
                                                  flight.monitor, flight.lockstep,
                                                  flight.script)
    end_time = flight.end_time
    landing = OverrunLanding(prog)
    flown = False
    last_line = 0.0
    clock: float | None = None
    first: tuple[float, float] | None = None  # (mission clock, wall) when it started
    while not flight.stop.requested:
        if lockstep is None:
            flight.executor.drain(0.05)
            clock = monitor.mission_clock()
            for line in monitor.events:  # quadcopters started live
                print(line, flush=True)
            monitor.events.clear()
        else:
            for line in lockstep.advance(run.supervisor.take_rejoining()):
                print(line, flush=True)
            clock = monitor.mission_clock(lockstep.now)
            if lockstep.now > 3 * end_time + args.startup_timeout + 60:
                print(f"{prog}: the mission clock did not start in sim time; stopping",
                      file=sys.stderr)
                flown = True
                break
        for line in run.supervisor.supervise(monitor, time.monotonic()):
            print(line, flush=True)
        if script is not None and script.poll() is not None:
            print(f"qf: {args.script} exited with {script.poll()}", flush=True)
            flown = True
            break
        run.faults.take_live(monitor, clock)
        if clock is not None:
            first = first or (clock, time.monotonic())
            run.faults.apply_due(monitor, clock)
            if clock >= end_time and not landing.waits(monitor.landing_in_overrun()):
                flown = True
                break
        if not args.quiet and time.monotonic() - last_line >= 5.0:
            last_line = time.monotonic()
            print(progress_line(run, monitor, clock, lockstep), flush=True)
        if lockstep is None and (time.monotonic() - started
                                 > args.startup_timeout + 3 * end_time + 60):
            print(f"{prog}: the mission clock did not advance as planned; stopping",
                  file=sys.stderr)
            flown = True
            break
    if lockstep is not None:
        return FlightEnd(flown, lockstep.real_time_factor)
    if first is not None and clock is not None and time.monotonic() > first[1]:
        return FlightEnd(flown, (clock - first[0]) / (time.monotonic() - first[1]))
    return FlightEnd(flown)


def stop_nodes(flight: Flight) -> list[str]:
    """Stop the script, every node (the recorder last) and this script's nodes and rclpy.

    :return: the nodes that did not end cleanly.
    """
    if flight.stop.requested:
        print(f"\n{flight.prog}: interrupted, stopping every node (recorder last)",
              file=sys.stderr)
    if flight.script is not None:
        flight.script.stop()
    unclean = flight.run.stop_all()
    flight.executor.destroy()
    rclpy.try_shutdown()
    return unclean


def finish(flight: Flight, end: FlightEnd, unclean: list[str],
           on_summary: Callable[[dict[str, Any]], None] | None = None,
           clock_choice: ClockChoice | None = None) -> int:
    """After the nodes stopped: say which did not end cleanly, recover and join the bag,
    write and print the summary, and return the exit code (:func:`fly`).

    :param end: how the flight loop ended.
    :param unclean: the nodes that did not end cleanly (:func:`stop_nodes`).
    """
    args, run, prog, stop, script = (flight.args, flight.run, flight.prog, flight.stop,
                                     flight.script)
    bag = run.bag
    if unclean:
        print(f"{prog}: nodes that did not end cleanly: {', '.join(unclean)} "
              f"(logs in {run.log_dir})",
              file=sys.stderr)
    disk_full = run.supervisor.disk_full
    if not (bag / "metadata.yaml").is_file():
        recovered = recover_unclosed_bag(bag)
        disk_full |= recovered.disk_full
        print(f"{prog}: the recorder did not close {bag}: {recovered.line}; see {run.log_dir}",
              file=sys.stderr)
    joined = join_produced(bag)
    if joined is not None:
        disk_full |= joined.disk_full
        print(f"{prog}: {joined.line}", file=sys.stderr)
    live = full_disk.live_errors(flight.monitor.agents)
    if disk_full:
        on_summary = _with_disk_full(bag, live, on_summary)
    summary = None
    if (bag / "metadata.yaml").is_file():
        summary = summarize_run(bag, args.mission, prog, clock=args.clock, layout=args.layout,
                                real_time_factor=end.real_time_factor, on_summary=on_summary,
                                clock_choice=clock_choice)
        print(f"qf: bag {bag}")
    if disk_full:
        code = full_disk.live_verdict(live, prog, flown=end.flown,
                                      expected=[a for _, a in run.quads], lost=run.lost_quads,
                                      tolerance=args.tolerance)
        print(full_disk.disk_full_line(bag), flush=True)
        if script is not None and not stop.requested:
            return script.verdict(prog)
        return stop.exit_code if stop.requested else code
    if stop.requested:
        return stop.exit_code
    if script is not None:  # the script judged the run
        return script.verdict(prog)
    if summary is None and not (bag / "metadata.yaml").is_file():
        return 1
    return verdict(summary, prog, flown=end.flown, expected=[a for _, a in run.quads],
                   lost=run.lost_quads, tolerance=args.tolerance)


def run_end(duration: float | None, planned: float, scripted: bool) -> float:
    """When the run ends [s; mission time]: at ``--duration`` when given; else with a script
    when it exits (never by the clock), else at the plan's end and settle (never for a
    mission flown by goals, whose plan has no end: until Ctrl-C)."""
    if duration:
        return duration
    return math.inf if scripted else planned


def _with_disk_full(bag: Path, live: dict[int, float],
                    then: Callable[[dict[str, Any]], None] | None
                    ) -> Callable[[dict[str, Any]], None]:
    """``summary.json`` of a run cut short by a full disk also says so: what the bag
    holds (``recording_stopped``) and the final errors of the live status."""
    def add(entries: dict[str, Any]) -> None:
        held = full_disk.recorded(bag)
        entries["recording_stopped"] = {
            "reason": "disk full", "messages": held.messages if held else 0,
            "until_s": held.until_s if held else float("nan")}
        entries["live_final_formation_error"] = {f"quad{a}": e for a, e in live.items()}
        if then is not None:
            then(entries)
    return add


def _failure(error: Exception) -> str:
    """What failed, in one line: a bag error says it all, anything else names its kind."""
    return str(error) if isinstance(error, BagError) else f"{type(error).__name__}: {error}"


def summarize_run(bag: Path, mission_file: Path, prog: str, *, clock: str, layout: str,
                  real_time_factor: float,
                  on_summary: Callable[[dict[str, Any]], None] | None = None,
                  clock_choice: ClockChoice | None = None) -> RunSummary | None:
    """After the flight: copy the mission into ``bag``, summarise the run, write
    ``summary.json`` and print the summary.

    Whatever the bag holds, this never raises: messages that cannot be decoded are
    skipped and counted by the summary itself, and any other failure is one line on
    stderr naming the bag and what failed. A failure after the summary was computed
    (``summary.json``, the printout) still returns it, so the verdict is kept.

    :param mission_file: the mission flown, copied into the bag folder for the analysis.
    :param on_summary: may add entries to the summary before it is written.
    :param clock_choice: how the clock was chosen: ``clock_requested``, ``clock_reason``
        and ``clock_measurement`` of the summary.
    :return: the summary, or None when the bag could not be summarised at all.
    """
    try:
        shutil.copyfile(mission_file, bag / "mission.yaml")
    except OSError as error:
        print(f"{prog}: {bag}: mission not copied into the bag folder: {error}",
              file=sys.stderr)
    try:
        summary = summarize(bag)
    except Exception as error:  # the verdict must end the run, not a traceback
        print(f"{prog}: {bag}: no summary, the bag could not be read: {_failure(error)}",
              file=sys.stderr)
        return None
    summary.clock, summary.layout, summary.real_time_factor = clock, layout, real_time_factor
    if clock_choice is not None:
        summary.clock_requested, summary.clock_reason = (str(clock_choice.requested),
                                                         clock_choice.reason)
        summary.clock_measurement = clock_choice.measurement()
    try:
        entries = summary.to_dict()
        if on_summary is not None:
            on_summary(entries)
        (bag / "summary.json").write_text(json.dumps(entries, indent=2, default=float))
    except Exception as error:  # the summary is still printed and judged
        print(f"{prog}: {bag}: summary.json not written: {_failure(error)}", file=sys.stderr)
    try:
        print(render(summary))
    except Exception as error:  # the verdict still comes from the summary
        print(f"{prog}: {bag}: summary not printed: {_failure(error)}", file=sys.stderr)
    return summary


def landed_on_command(quad: QuadSummary) -> bool:
    """A quadcopter that ended ``landed`` while a station still commanded it (a land
    goal, ``land_all``, a release): where it was told to be, whatever its slot.
    One that landed hearing no one (source ``none``) did not arrive."""
    return quad.final_mode == AgentMode.LANDED and quad.final_source != CommandSource.NONE


def verdict(summary: RunSummary | None, prog: str, *, flown: bool, expected: Collection[int],
            lost: Collection[int], tolerance: float) -> int:
    """The exit code of a run: 0 when it flew to its end and every quadcopter it
    flew, except those lost to kills, ended within ``tolerance`` [m] of its slot or
    landed on command (:func:`landed_on_command`); else 1.

    Says on stderr which quadcopters were lost, late, or had no status read.

    :param summary: the run's summary; None (it could not be read) is 1.
    :param flown: the flight reached its planned end (not given up on).
    :param expected: the quadcopters flown.
    :param lost: those killed for good (not counted as arrivals).
    """
    if lost:
        print(f"{prog}: lost to kills (not counted as arrivals): "
              f"{', '.join(f'quad{a}' for a in sorted(lost))}", file=sys.stderr)
    if summary is None:
        return 1
    late = [f"quad{q.agent}" for q in summary.quads
            if q.final_formation_error > tolerance and q.agent not in lost
            and not landed_on_command(q)]
    unread = sorted(set(expected) - {q.agent for q in summary.quads})
    if flown and late:
        print(f"{prog}: not within {tolerance:g} m of the slot at the end: {', '.join(late)}",
              file=sys.stderr)
    if flown and unread:
        print(f"{prog}: no status read from {', '.join(f'quad{a}' for a in unread)}",
              file=sys.stderr)
    return 0 if flown and not late and not unread else 1
