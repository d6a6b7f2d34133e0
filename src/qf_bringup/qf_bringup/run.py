"""One run of a mission: its processes, the scripted faults and the progress line.

``tools/run_mission.py`` is the command line over this; the run's monitor
(:mod:`qf_bringup.monitor`) sees the graph, and :mod:`qf_bringup.processes`
starts and stops the nodes.
"""

from __future__ import annotations

import atexit
import json
import math
import os
import signal
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any, Protocol

from qf_agent.settings import AgentSettings
from qf_bag.errors import DISK_FULL_EXIT
from qf_bag.recorder_node import RecorderSettings
from qf_common.lockstep import RECORDER_NODE, STEP_NS
from qf_core.node_kinds import QUADCOPTER_KINDS, NodeKind
from qf_core.signing import agent_holder, write_key_pair, write_run_keys
from qf_core.stamps import seconds
from qf_core.vocabulary import AgentMode, KillTarget, RunClock
from qf_mission import Fault, FaultKind, Mission, parse_live_fault, relay_neighbours
from qf_mission.fault_events import FaultEdge, FaultEvent, FaultSchedule, fault_events
from qf_ros.bootstrap import ignore_stop_signals

from . import processes as proc
from .crashes import DEFAULT_RESPAWN_LIMIT, CrashBook
from .lockstep import STEP_PHASE, TICK_PHASE, Barrier, expected_subscribers, participants
from .monitor import MissionMonitor, Seen, fmt
from .node_spec import NodeSpec

REAPPLY_PERIOD = 2.0  # [s] between attempts to hand a restarted station the cuts in force
REAPPLY_TRIES = 10
LOST_AFTER = 1.0  # [s] an agent status older than this shows the agent LOST
REJOIN_TIMEOUT = 60.0  # [s; wall] longest hold of the lockstep clock for a restarted node
RESEND_PERIOD = 0.25  # [s; wall] a step or tick not acknowledged by then is sent again
EXIT_CHECK_AFTER = 0.05  # [s; wall] a phase waits this long before it looks for exited processes
NOT_RECORDED = frozenset(RecorderSettings().exclude_topics)  # the recorder's defaults
RECORDER_STOPS: dict[int, str] = {DISK_FULL_EXIT: "disk full"}
"""Exit statuses of the recorder that mean it stopped for good (no respawn), and why."""
DISK_FULL = RECORDER_STOPS[DISK_FULL_EXIT]
CLOCKS: tuple[str, ...] = tuple(RunClock)
"""``run_mission.py --clock``: ``auto`` (measure, then one of the others), real time, or
lockstep sim time over ``/clock`` (:class:`~.clock_choice.RunClock`)."""


class OtherFault(Protocol):
    """A fault the mission does not know, scheduled with the mission's and applied by
    :meth:`Run.apply_other` of a subclass (a multi-host run's pulled link)."""

    @property
    def at(self) -> float:
        """When it begins [s; mission time]."""


class StopRequest:
    """SIGINT and SIGTERM only set a flag that the run's loops check.

    Nothing is raised in the middle of a call: a KeyboardInterrupt inside
    ``take_message``, or rclpy's own handler shutting the context under
    ``spin_once`` (ExternalShutdownException), made a Ctrl-C end the script
    with a traceback and exit code 1 at unlucky moments. A second signal while
    the nodes stop changes nothing: the recorder is still closed last.
    """

    def __init__(self) -> None:
        self.signum: int | None = None

    def install(self) -> None:
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, self._on_signal)
        atexit.register(ignore_stop_signals)  # a late second Ctrl-C must not kill the exit

    def _on_signal(self, signum: int, frame: object) -> None:
        if self.signum is None:
            self.signum = signum

    @property
    def requested(self) -> bool:
        return self.signum is not None

    @property
    def exit_code(self) -> int:
        """128 + the signal number, as a shell reports it: 130 for SIGINT, 143 for SIGTERM."""
        return 128 + (self.signum or signal.SIGINT)



class Run:
    """The processes of one run, the faults it applies and its progress line.

    :param mission: the validated mission.
    :param mission_file: its file, which the ground stations load too.
    :param bag: the run's bag folder (created by the recorder).
    :param domain: the run's ``ROS_DOMAIN_ID``.
    :param layout: one of :data:`qf_bringup.processes.LAYOUTS`.
    :param executor: executor of composed processes, one of :data:`.container.EXECUTORS`.
    :param clock: ``wall`` or ``lockstep`` (``auto`` is settled before: :func:`.session.prepare`).
    :param respawn_limit: respawns per process that dies unexpectedly (:mod:`.crashes`).
    """

    RECORD_WHERE_PRODUCED = True
    """Composed processes record their 100 Hz topics themselves (one host: one disk)."""

    def __init__(self, mission: Mission, mission_file: Path, bag: Path, domain: int,
                 layout: str = "per-node", executor: str = "lean",
                 clock: str = "wall", respawn_limit: int = DEFAULT_RESPAWN_LIMIT) -> None:
        self.mission, self.bag, self.layout, self.clock = mission, bag, layout, clock
        self.log_dir = bag.parent / f".{bag.name}.logs"
        self.env = proc.run_environment(domain)
        if clock == "lockstep":
            # A step's data must be in its readers before the acknowledgement that
            # follows it: asynchronous publishing hands samples of different writers
            # to a sender thread that does not keep their order (a composed plant saw
            # the step before its agent's control). In lockstep a slow publish only
            # slows the run down, it changes nothing.
            self.env["RMW_FASTRTPS_PUBLICATION_MODE"] = "SYNCHRONOUS"
        # one key pair per station and agent, owner-only, next to the bag and never in it
        self.key_dir = bag.parent / f".{bag.name}.keys"
        bag.parent.mkdir(parents=True, exist_ok=True)
        keys = self.keys = write_run_keys(self.key_dir, proc.key_holders(mission))
        self.common: dict[str, object] = {"use_sim_time": clock == "lockstep"}
        if clock == "lockstep":
            self.common["lockstep"] = True
        self.nodes = proc.mission_nodes(mission, mission_file, bag,
                                        lockstep=clock == "lockstep", keys=keys)
        self.processes = proc.group_processes(self.nodes, layout, os.cpu_count() or 1, executor)
        self.recorded_where_produced = (proc.record_where_produced(self.processes)
                                        if self.RECORD_WHERE_PRODUCED else ())
        self.quads = [(f.id, a.id) for f in mission.formations for a in f.agents]
        self.pending: FaultSchedule[Fault | OtherFault] = FaultSchedule(
            fault_events(sorted(mission.faults, key=lambda f: f.at)))
        self.cut_uplinks: set[int] = set()
        self.cut_relays: dict[int, set[int]] = {}
        self.crashes = CrashBook(respawn_limit)
        self.live_results: dict[str, tuple[bool, str]] = {}  # live request id -> answer
        self.rejoining: set[str] = set()  # restarted nodes, for the lockstep clock
        self.graph_up_after: float | None = None  # [s; wall] from the start to the graph up

    def node(self, kind: NodeKind, formation: int = 0, agent: int = 0) -> NodeSpec:
        return next(n for n in self.nodes
                    if n.kind == kind and n.formation == formation and n.agent == agent)

    def process(self, kind: NodeKind, formation: int = 0, agent: int = 0) -> proc.NodeProcess:
        """The process that hosts the node: a fault on it acts on every node it hosts."""
        node = self.node(kind, formation, agent)
        return next(p for p in self.processes if node in p.nodes)

    def start_all(self) -> None:
        recorder = self.processes[0]
        proc.start(recorder, self.log_dir, self.env)
        for p in self.processes[1:]:
            proc.start(p, self.log_dir, self.env)

    def stop_all(self) -> list[str]:
        """Stop every node, the recorder last; return the nodes that did not end cleanly."""
        nodes = [p for p in self.processes if p.kind != NodeKind.RECORDER]
        proc.stop(nodes, timeout=10.0)
        proc.stop([self.processes[0]], timeout=30.0)
        unclean = []
        for p in self.processes:
            if p.popen is None:
                continue
            code = p.popen.returncode
            killed_by_fault = p.label in self.crashes.killed and code == -signal.SIGKILL
            # 128 + signal: stopped before rclpy was up (qf_ros.bootstrap), also clean
            stopped_early = code in (128 + signal.SIGINT, 128 + signal.SIGTERM)
            stopped = p.label in self.crashes.stopped  # said why, when it exited (supervise)
            if code != 0 and not killed_by_fault and not stopped_early and not stopped:
                unclean.append(f"{p.name} (exit code {code})")
        return unclean

    def start_quad(self, request: Any, barrier: Barrier | None) -> str:
        """Start the plant and agent of a quadcopter taken in live, in one process.

        Its relay neighbours are the formation's quadcopters whose mission slots are
        within δ (``neighbour_range``) of its slot, eq. 1. The process is stopped with
        the run's.

        :param request: a ``Membership`` request (formation, agent, offset, start).
        :param barrier: the lockstep barrier, which waits for it from its first
            acknowledgement; None on the wall clock.
        :return: '' or why it was not started.
        """
        formation, agent = int(request.formation), int(request.agent)
        if formation not in self.mission.formation_ids:
            return (f"formation {formation} is not in the mission "
                    f"({list(self.mission.formation_ids)})")
        if any(a == agent for _, a in self.quads):
            return f"quad{agent} runs already"
        plan = self.mission.formation(formation)
        offset = (request.offset.x, request.offset.y, request.offset.z)
        start = (request.start.x, request.start.y, request.start.z)
        delta = AgentSettings().neighbour_range
        ids = [*plan.agent_ids, agent]
        graph = relay_neighbours([*(a.offset for a in plan.agents), offset], ids, delta)
        members = [a for f, a in self.quads if f == formation] + [agent]
        if not self.keys.private(agent_holder(agent)).exists():  # taken in again: its own pair
            write_key_pair(self.keys, agent_holder(agent))
        nodes = proc.quad_nodes(self.mission, formation, agent, offset, start,
                                graph.get(agent, []), members, self.common, self.keys)
        process = proc.NodeProcess(f"container_formation{formation}_quad{agent}", nodes)
        proc.start(process, self.log_dir, self.env)
        self.nodes += nodes
        self.processes.append(process)
        self.quads.append((formation, agent))
        if barrier is not None:
            for node in nodes:
                barrier.expect(node.name, node.kind)
        return ""

    # -- faults ---------------------------------------------------------------
    def mission_clock(self, monitor: MissionMonitor,
                      sim_now: float | None = None) -> float | None:
        """The mission time [s] (of the formation furthest on), None before the start.

        :param sim_now: sim time [s] in a lockstep run.
        """
        times = [t for f in self.mission.formation_ids
                 if (t := monitor.mission_time(f, sim_now)) is not None]
        return max(times) if times else None

    def apply_due_faults(self, monitor: MissionMonitor, now: float) -> None:
        while (event := self.pending.pop_due(now)) is not None:
            self.apply(monitor, event, now)

    def apply(self, monitor: MissionMonitor, event: FaultEvent[Fault | OtherFault],
              now: float) -> None:
        fault, edge = event.fault, event.edge
        if not isinstance(fault, Fault):
            self.apply_other(event, now)
            return
        kind = fault.kind
        say = f"[fault t={now:6.1f} s] {kind} {event.label}"
        if edge == FaultEdge.REAPPLY:
            if not self.push_uplink_cuts(monitor, say) and event.attempt < REAPPLY_TRIES:
                self.pending.push(FaultEvent(now + REAPPLY_PERIOD, FaultEdge.REAPPLY, fault,
                                             event.attempt + 1))
            return
        if kind == FaultKind.CUT_UPLINK:
            agent = _number(fault.agent)
            (self.cut_uplinks.add if edge == FaultEdge.BEGIN else self.cut_uplinks.discard)(agent)
            print(f"{say}: uplink ground station -> quad{agent}", flush=True)
            self.push_uplink_cuts(monitor, say)
        elif kind == FaultKind.CUT_RELAY:
            src, dst = _number(fault.from_agent), _number(fault.to_agent)
            cut = self.cut_relays.setdefault(dst, set())
            (cut.add if edge == FaultEdge.BEGIN else cut.discard)(src)
            receiver = self.node(NodeKind.AGENT, self.mission.formation_of(dst).id, dst)
            error = monitor.set_parameter(receiver.name, "cut_relays_from", sorted(cut) or [0])
            print(f"{say}: relay quad{src} -> quad{dst}" + (f" ({error})" if error else ""),
                  flush=True)
        elif kind in (FaultKind.STOP_STATION, FaultKind.KILL) and edge == FaultEdge.BEGIN:
            target = self.fault_process(fault)
            if not target.running:
                print(f"{say}: {target.name} is not running; nothing to kill", flush=True)
                return
            proc.kill(target)
            self.crashes.on_kill(target.label)
            print(f"{say}: killed {target.name} (kill -9){self.hosted(target)}", flush=True)
        elif kind in (FaultKind.RESTART_STATION, FaultKind.KILL):
            target = self.fault_process(fault)
            if target.running:
                print(f"{say}: {target.name} is running already", flush=True)
                return
            self.restart(target, monitor)
            print(f"{say}: restarted {target.name}{self.hosted(target)}", flush=True)
            if self.cut_uplinks and any(n.kind == NodeKind.GROUND_STATION for n in target.nodes):
                # a restarted station must honour the cuts still in force
                self.pending.push(FaultEvent(now + REAPPLY_PERIOD, FaultEdge.REAPPLY, fault))

    def take_live_faults(self, monitor: MissionMonitor, now: float | None) -> None:
        """Apply the faults ``tools/qf_fault.py kill`` asked for, and answer each request.

        :param now: mission time [s]; None before the mission clock started.
        """
        while monitor.fault_requests:
            text = monitor.fault_requests.pop(0)
            try:
                request = json.loads(text)
                request_id, raw = str(request["id"]), request["fault"]
            except (ValueError, KeyError, TypeError) as error:
                print(f"[fault] refused a live request {text[:80]!r}: {error}", flush=True)
                continue
            if not monitor.first_time(request_id):
                ok, line = self.live_results.get(request_id, (False, "still being applied"))
                monitor.answer_fault(request_id, ok, line)
                continue
            try:
                fault = parse_live_fault(raw, self.mission)
                if now is None:
                    raise ValueError("the mission has not started yet")
            except ValueError as error:
                ok, line = False, str(error)
            else:
                fault = replace(fault, at=now)
                self.apply(monitor, FaultEvent(now, FaultEdge.BEGIN, fault), now)
                if fault.restart_after is not None:
                    self.pending.push(FaultEvent(fault.until, FaultEdge.RESTART, fault))
                ok, line = True, f"applied at mission time {now:.2f} s: {raw}"
            print(f"[fault] live request {raw}: {'applied' if ok else 'refused: ' + line}",
                  flush=True)
            self.live_results[request_id] = (ok, line)
            monitor.answer_fault(request_id, ok, line)

    def apply_other(self, event: FaultEvent[OtherFault], now: float) -> None:
        """Apply a fault that is not the mission's: a subclass's own kind (a multi-host
        run's pulled link, :class:`~.multihost.plan.MultihostRun`); none here."""
        raise TypeError(f"no fault of this run: {event.fault!r}")

    def fault_process(self, fault: Fault) -> proc.NodeProcess:
        """The process a station or kill fault acts on."""
        target = fault.target or KillTarget.STATION
        if target == KillTarget.RECORDER:
            return self.process(NodeKind.RECORDER)
        if target == KillTarget.STATION:
            return self.process(NodeKind.GROUND_STATION, _number(fault.formation))
        agent = _number(fault.agent)
        return self.process(NodeKind(target), self.mission.formation_of(agent).id, agent)

    @staticmethod
    def hosted(process: proc.NodeProcess) -> str:
        """``" with every node it hosts: ..."`` for a composed process, else ``""``."""
        if len(process.nodes) == 1:
            return ""
        return f" with every node it hosts: {', '.join(n.name for n in process.nodes)}"

    def restart(self, process: proc.NodeProcess, monitor: MissionMonitor) -> None:
        """Start a dead process again (:meth:`prepare_restart`)."""
        self.prepare_restart(process, monitor.agents)
        proc.start(process, self.log_dir, self.env)
        self.crashes.on_restart(process.label)
        self.rejoining.update(n.name for n in process.nodes)

    def take_rejoining(self) -> list[str]:
        """Nodes restarted since the last call (the lockstep clock waits for them)."""
        names, self.rejoining = sorted(self.rejoining), set()
        return names

    @staticmethod
    def prepare_restart(process: proc.NodeProcess, agents: dict[int, Seen]) -> None:
        """The parameters a process restarts with: the recorder records the next split of
        its bag, a plant starts at rest where its quadcopter was last reported (the
        simulator's state died with it; on the ground if never reported).

        :param agents: the monitor's latest status per quadcopter.
        """
        for node in process.nodes:
            if node.kind == NodeKind.RECORDER:
                node.parameters["append"] = True
            elif node.kind == NodeKind.PLANT:
                seen = agents.get(node.agent)
                position = getattr(getattr(seen, "message", None), "position", None)
                if position is not None and all(math.isfinite(v) for v in
                                                (position.x, position.y, position.z)):
                    node.parameters["initial_position"] = [
                        float(position.x), float(position.y), max(float(position.z), 0.0)]

    def supervise(self, monitor: MissionMonitor, wall: float) -> list[str]:
        """Respawn what died unexpectedly, with backoff and limit (:mod:`.crashes`).

        :param wall: now [s; monotonic wall clock of this script].
        :return: lines to print.
        """
        lines = []
        for p in self.processes:
            if (p.popen is not None and not p.running
                    and not self.crashes.expected_dead(p.label)):
                code = p.popen.returncode
                why = RECORDER_STOPS.get(code) if p.kind == NodeKind.RECORDER else None
                lines.append(self.crashes.on_exit(p.label, code, wall, why).line
                             + self.hosted(p))
        for label in self.crashes.due_now(wall):
            p = next(q for q in self.processes if q.label == label)
            self.restart(p, monitor)
            lines.append(f"[respawn] {label} started again")
        return lines

    @property
    def disk_full(self) -> bool:
        """Whether the recorder stopped because the bag's disk is full."""
        return self.crashes.stopped.get(self.process(NodeKind.RECORDER).label) == DISK_FULL

    def quad_process_dead(self, kind: NodeKind, formation: int, agent: int) -> bool:
        """Whether the process hosting that quadcopter's node has died."""
        p = self.process(kind, formation, agent)
        return p.popen is not None and not p.running

    @property
    def lost_quads(self) -> set[int]:
        """Quadcopters whose agent or plant is dead for good (killed without a restart, or
        given up on): they cannot finish in their slots."""
        dead = self.crashes.killed | self.crashes.given_up
        pending = {self.fault_process(e.fault).label for e in self.pending
                   if e.edge == FaultEdge.RESTART and isinstance(e.fault, Fault)}
        return {a for f, a in self.quads
                if any(self.process(k, f, a).label in dead - pending
                       for k in QUADCOPTER_KINDS)}

    def push_uplink_cuts(self, monitor: MissionMonitor, say: str) -> bool:
        """Every running station stops sending on the cut links (either may cover a formation).

        :return: False when a station did not take them (e.g. still starting).
        """
        ok = True
        for p in self.processes:
            if p.kind == NodeKind.GROUND_STATION and p.running:
                error = monitor.set_parameter(p.name, "cut_uplinks",
                                              sorted(self.cut_uplinks) or [0])
                if error:
                    ok = False
                    print(f"{say}: {error}", flush=True)
        return ok

    # -- progress ---------------------------------------------------------------
    def progress_line(self, monitor: MissionMonitor, clock: float | None,
                      lockstep: LockstepClock | None = None) -> str:
        parts = [f"t={fmt(clock, '6.1f')} s"]
        if lockstep is not None:
            dead = sorted(lockstep.barrier.dead)
            parts.append(f"sim={lockstep.now:.2f} s x{lockstep.real_time_factor:.1f}"
                         + (f" dead:{','.join(dead)}" if dead else ""))
        for formation in self.mission.formation_ids:
            seen = monitor.stations.get(formation)
            if self.quad_process_dead(NodeKind.GROUND_STATION, formation, 0):
                parts.append(f"GS{formation}:DEAD")
            elif seen is not None:
                msg: Any = seen.message
                covering = ",".join(map(str, msg.covering)) or "-"
                lost = ",".join(f"q{a}" for a in msg.agents_lost)
                parts.append(f"GS{formation}:{msg.phase}/{covering}"
                             + (f" lost:{lost}" if lost else ""))
        now = lockstep.now if lockstep is not None else time.monotonic()
        for formation, agent in self.quads:
            seen = monitor.agents.get(agent)
            if self.quad_process_dead(NodeKind.AGENT, formation, agent):
                parts.append(f"q{agent}:DEAD")
                continue
            if seen is None:
                parts.append(f"q{agent}:?")
                continue
            status: Any = seen.message
            heard = seen.at if lockstep is None else seconds(status.header.stamp)
            if now - heard > LOST_AFTER:
                parts.append(f"q{agent}:LOST")
                continue
            if status.odometry_lost:
                parts.append(f"q{agent}:NO-ODOM")
                continue
            if status.mode == AgentMode.OVERRUN:  # below its stable rate: holding or landing
                parts.append(f"q{agent}:OVERRUN@{status.control_rate:.0f}Hz")
                continue
            e = status.formation_error
            err = (e.x**2 + e.y**2 + e.z**2) ** 0.5
            source = str(status.command_source)
            src = {"ground_station": "GS", "none": "--"}.get(source,
                                                             source.replace("relay:quad", "R"))
            parts.append(f"q{agent}:{src}/{err:.1f}m")
        return " ".join(parts)


class LockstepClock:
    """The run's clock in lockstep: steps the graph through the monitor (:mod:`.lockstep`).

    :param run: the run (its nodes are the participants).
    :param monitor: the monitor, built with :attr:`barrier`.
    :param max_speed: at most this many sim seconds per wall second; None: no cap.
    """

    def __init__(self, run: Run, timeout: float, max_speed: float | None = None) -> None:
        self.barrier = Barrier(participants(run.nodes), timeout)
        self.run = run
        self.expected = expected_subscribers(run.nodes, [p.nodes for p in run.processes],
                                             run.recorded_where_produced)
        self.max_speed = max_speed
        self.now_ns = 0
        self._wall0: float | None = None
        self.monitor: MissionMonitor | None = None
        self.stopping: Callable[[], bool] = lambda: False  # a stop request ends a hold
        self._recorder_back = False  # a restarted recorder is subscribing again
        self.live_expected = self.expected  # counted over the processes alive (restarts)
        self._counted: frozenset[str] = frozenset()  # the processes that table counts

    @property
    def now(self) -> float:
        """Sim time [s]."""
        return self.now_ns * 1e-9

    @property
    def real_time_factor(self) -> float:
        """Sim seconds per wall second since the first step (NaN before it)."""
        if self._wall0 is None or time.monotonic() <= self._wall0:
            return float("nan")
        return self.now / (time.monotonic() - self._wall0)

    def waiting_for(self) -> list[str]:
        """What keeps the clock at 0: participants not announced, topics not matched."""
        assert self.monitor is not None
        missing = sorted(set(self.barrier.participants) - self.barrier.announced)
        return missing + self.monitor.matched(self.expected)

    def advance(self, restarted: list[str] | None = None) -> list[str]:
        """One step: the plants integrate [t, t + h], then tick t + h.

        :param restarted: nodes (re)started since the last step: the step waits until
            they have announced themselves, at most :data:`REJOIN_TIMEOUT` wall seconds.
        :return: lines to print (participants declared dead or taken back).
        """
        assert self.monitor is not None
        if self._wall0 is None:
            self._wall0 = time.monotonic()
        if restarted or self._alive() != self._counted:
            self.publish_subscribers()  # without the subscribers that are gone
        self.barrier.expect_rejoin(restarted or [])
        if RECORDER_NODE in (restarted or []):
            self._recorder_back, self.monitor.recorder_ready = True, False
        lines = self._await_rejoin()
        stamp = self.now_ns + STEP_NS
        lines += self._phase(STEP_PHASE, stamp, self.monitor.publish_step)
        lines += self._phase(TICK_PHASE, stamp, self.monitor.publish_clock)
        self.now_ns = stamp
        if self.max_speed is not None:
            ahead = self.now / self.max_speed - (time.monotonic() - self._wall0)
            if ahead > 0:
                time.sleep(ahead)
        return lines

    def publish_subscribers(self) -> None:
        """Tell participants how many subscriptions each topic has, counted over the
        processes alive now: a participant announces itself once its publishers have
        that many (:class:`qf_common.lockstep.LockstepParticipant`)."""
        assert self.monitor is not None
        self._counted = self._alive()
        alive = [p.nodes for p in self.run.processes if p.label in self._counted]
        self.live_expected = expected_subscribers([n for g in alive for n in g], alive,
                                                  self.run.recorded_where_produced)
        self.monitor.publish_subscribers(self.live_expected)

    def _alive(self) -> frozenset[str]:
        """The processes not found exited (not started yet counts as alive): a process
        that exits, a recorder stopped by a full disk, is no longer counted."""
        return frozenset(p.label for p in self.run.processes
                         if p.popen is None or p.popen.poll() is None)

    def exited(self) -> set[str]:
        """Participants whose process has exited (killed, crashed): no waiting for them."""
        return {n.name for p in self.run.processes
                if p.popen is not None and p.popen.poll() is not None for n in p.nodes}
    def _awaited(self) -> list[str]:
        """Restarted participants not announced yet, and topics a restarted recorder lacks."""
        assert self.monitor is not None
        waiting = self.barrier.awaited()
        if self._recorder_back:  # not the topics it never records (the steps)
            topics = self.monitor.unrecorded(t for t in self.expected if t not in NOT_RECORDED)
            missing = [f"{len(topics)} topics"] if topics else []
            # and /clock matched with its reader: without a clock it records nothing
            if self.monitor.clock_readers() < self.live_expected.get("/clock", 0):
                missing.append("/clock")
            if not self.monitor.recorder_ready:  # its readers matched, its clock running
                missing.append("its announcement")
            self._recorder_back = bool(missing)
            waiting += [f"/recorder ({', '.join(missing)})"] if missing else []
        return waiting

    def _await_rejoin(self) -> list[str]:
        """Hold the clock until restarted participants announce themselves and a restarted
        recorder subscribes to every topic that has a publisher (or time out)."""
        assert self.monitor is not None
        if not self._awaited():
            return []
        start = sent = time.monotonic()
        while (waiting := self._awaited()) and not self.stopping():
            if time.monotonic() - start > REJOIN_TIMEOUT:
                self.barrier.rejoining.clear()
                self._recorder_back = False
                return [f"[lockstep t={self.now:.2f} s] {', '.join(waiting)}: restarted but "
                        f"not back after {REJOIN_TIMEOUT:g} s; the clock goes on without it"]
            self.monitor.spin_once(0.02)
            # the time so far, for a restarted recorder (it stamps from it); only once the
            # participants are back: a node's first /clock fires its timers, and an
            # acknowledgement sent before its writer matched the clock's reader is lost
            if (self._recorder_back and not self.barrier.awaited()
                    and time.monotonic() - sent > RESEND_PERIOD):
                self.monitor.publish_clock(self.now_ns)
                sent = time.monotonic()
        lines = [f"[lockstep t={self.now:.2f} s] clock held {time.monotonic() - start:.1f} s "
                 "for restarted nodes to rejoin"] + self.monitor.events
        self.monitor.events.clear()
        return lines

    def _phase(self, phase: str, stamp: int, send: Callable[[int], None]) -> list[str]:
        assert self.monitor is not None
        start = time.monotonic()
        self.barrier.begin(phase, stamp, start)
        send(stamp)
        sent = start
        lines: list[str] = []
        while True:
            now = time.monotonic()
            wait = self.barrier.wait
            exited = self.exited() if now - start > EXIT_CHECK_AFTER else set()
            done, dead = self.barrier.complete(now, exited)
            lines += [f"[lockstep t={stamp * 1e-9:.2f} s] {n}: no acknowledgement, "
                      + ("its process exited" if n in exited else f"silent for {wait:.3g} s")
                      + ", declared dead (the clock goes on without it)" for n in dead]
            if done:
                break
            self.monitor.drain(0.01)
            if time.monotonic() - sent > RESEND_PERIOD:  # best-effort /clock readers
                send(stamp)
                sent = time.monotonic()
        lines += self.monitor.events
        self.monitor.events.clear()
        return lines


def _number(value: int | None) -> int:
    """A fault's quadcopter or formation, which the mission's checks require for its kind."""
    if value is None:
        raise ValueError("a fault without the quadcopter or formation its kind acts on")
    return value
