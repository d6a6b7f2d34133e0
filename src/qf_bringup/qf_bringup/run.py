"""One run of a mission: its processes and nodes, and in lockstep the run's clock.

``tools/run_mission.py`` is the command line over this (:mod:`qf_bringup.session`
flies it). :mod:`qf_bringup.processes` starts and stops the nodes; a :class:`Run`
composes the :class:`~.supervisor.Supervisor` (crashes and respawns) and the
:class:`~.fault_injection.FaultInjection` (scripted and live faults); the run's
monitor (:mod:`qf_bringup.monitor`) sees the graph, and :mod:`qf_bringup.progress`
makes the progress line.
"""

from __future__ import annotations

import atexit
import os
import signal
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from rosgraph_msgs.msg import Clock

from qf_agent.settings import AgentSettings
from qf_bag.recorder_node import RecorderSettings
from qf_core.node_kinds import NodeKind
from qf_core.signing import agent_holder, write_key_pair, write_run_keys
from qf_core.stamps import nanoseconds, time_of
from qf_core.vocabulary import RunClock
from qf_interfaces.msg import LockstepAck, LockstepSubscribers
from qf_lockstep.clock_side import Barrier, participants, plants_step_on_clock
from qf_lockstep.node_side import LOCKSTEP_QOS, SUBSCRIBERS_QOS
from qf_lockstep.protocol import (
    ACK_TOPIC,
    CLOCK_TOPIC,
    RECORDER_NODE,
    STEP_NS,
    STEP_PHASE,
    STEP_TICK_PHASE,
    STEP_TOPIC,
    SUBSCRIBERS_TOPIC,
    TICK_PHASE,
)
from qf_mission import Mission, relay_neighbours
from qf_mission.fault_events import FaultEvent
from qf_ros.bootstrap import ignore_stop_signals

from . import processes as proc
from .crashes import DEFAULT_RESPAWN_LIMIT
from .fault_injection import FaultInjection, OtherFault
from .node_spec import NodeSpec
from .run_executor import CountingNode, RunExecutor
from .subscriptions import lockstep_table
from .supervisor import Supervisor

REJOIN_TIMEOUT = 60.0  # [s; wall] longest hold of the lockstep clock for a restarted node
RESEND_PERIOD = 0.25  # [s; wall] a step or tick not acknowledged by then is sent again
EXIT_CHECK_AFTER = 0.05  # [s; wall] a phase waits this long before it looks for exited processes
NOT_RECORDED = frozenset(RecorderSettings().exclude_topics)  # the recorder's defaults
CLOCK_NODE = "qf_lockstep_clock"  # the node that publishes /clock in a lockstep run
CLOCKS: tuple[str, ...] = tuple(RunClock)
"""``run_mission.py --clock``: ``auto`` (measure, then one of the others), real time, or
lockstep sim time over ``/clock`` (:class:`~.clock_choice.RunClock`)."""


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
    """The processes and nodes of one run; its supervisor and its fault injection.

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
        # lockstep in one phase where every plant's agent is in its process (composed layouts)
        self.one_phase = clock == "lockstep" and plants_step_on_clock(
            [p.nodes for p in self.processes])
        for p in self.processes:
            p.plants_step_on_clock = self.one_phase
        if self.RECORD_WHERE_PRODUCED:  # the containers record their 100 Hz topics
            proc.record_where_produced(self.processes)
        self.quads = [(f.id, a.id) for f in mission.formations for a in f.agents]
        self.supervisor = Supervisor(self, respawn_limit)
        self.faults = FaultInjection(self, self.supervisor, self.apply_other)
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
            killed_by_fault = p.label in self.supervisor.crashes.killed and code == -signal.SIGKILL
            # 128 + signal: stopped before rclpy was up (qf_ros.bootstrap), also clean
            stopped_early = code in (128 + signal.SIGINT, 128 + signal.SIGTERM)
            stopped = p.label in self.supervisor.crashes.stopped  # said why, when it exited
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
        process = proc.NodeProcess(f"container_formation{formation}_quad{agent}", nodes,
                                   plants_step_on_clock=self.one_phase)
        proc.start(process, self.log_dir, self.env)
        self.nodes += nodes
        self.processes.append(process)
        self.quads.append((formation, agent))
        if barrier is not None:
            for node in nodes:
                barrier.expect(node.name, node.kind)
        return ""

    def quad_process_dead(self, kind: NodeKind, formation: int, agent: int) -> bool:
        """Whether the process hosting that quadcopter's node has died."""
        p = self.process(kind, formation, agent)
        return p.popen is not None and not p.running

    def apply_other(self, event: FaultEvent[OtherFault], now: float) -> None:
        """Apply a fault that is not the mission's: a subclass's own kind (a multi-host
        run's pulled link, :class:`~.multihost.plan.MultihostRun`); none here."""
        raise TypeError(f"no fault of this run: {event.fault!r}")

    @property
    def lost_quads(self) -> set[int]:
        """Quadcopters whose agent or plant is dead for good (killed without a restart to
        come, or given up on): they cannot finish in their slots."""
        return self.supervisor.lost_quads(self.faults.restarting())


class LockstepClockNode(CountingNode):
    """The lockstep clock's node: ``/clock``, ``/lockstep/step`` and the subscribers table
    out, the acknowledgements in (:mod:`qf_lockstep.node_side`), handed to the barrier as
    they arrive.

    :param barrier: the run's barrier (:class:`qf_lockstep.clock_side.Barrier`).
    :param events: where the lines of the acknowledgements go, with the monitor's
        (:attr:`~.monitor.MissionMonitor.events`: one list, in the order they came).
    """

    def __init__(self, barrier: Barrier, events: list[str]) -> None:
        super().__init__(CLOCK_NODE, start_parameter_services=False)
        self.barrier, self.events = barrier, events
        self.recorder_ready = False  # a restarted recorder announced it records
        self._clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, LOCKSTEP_QOS)
        self._step_pub = self.create_publisher(Clock, STEP_TOPIC, LOCKSTEP_QOS)
        self._subscribers_pub = self.create_publisher(LockstepSubscribers,
                                                      SUBSCRIBERS_TOPIC, SUBSCRIBERS_QOS)
        self.create_subscription(LockstepAck, ACK_TOPIC, self._on_ack, LOCKSTEP_QOS)

    def _on_ack(self, msg: LockstepAck) -> None:
        self.handled += 1
        stamp_ns = nanoseconds(msg.stamp)
        if msg.node == RECORDER_NODE:  # a restarted recorder is ready: not a participant
            self.recorder_ready = True
            return
        for node in (msg.node, *msg.nodes):  # a composed process acknowledges for all its nodes
            event = self.barrier.on_ack(node, stamp_ns)
            if event is not None:
                self.events.append(event)

    def publish_step(self, stamp_ns: int) -> None:
        """``/lockstep/step``: the plants integrate up to ``stamp_ns`` [ns; sim time]."""
        self._step_pub.publish(Clock(clock=time_of(stamp_ns)))

    def publish_clock(self, stamp_ns: int) -> None:
        """``/clock``: sim time is ``stamp_ns`` [ns]."""
        self._clock_pub.publish(Clock(clock=time_of(stamp_ns)))

    def clock_readers(self) -> int:
        """Subscriptions matched with the clock's ``/clock`` writer."""
        return int(self._clock_pub.get_subscription_count())

    def publish_subscribers(self, expected: dict[str, int]) -> None:
        """``/lockstep/subscribers``: how many subscriptions each topic has (latched)."""
        self._subscribers_pub.publish(LockstepSubscribers(
            topics=list(expected), counts=list(expected.values())))

    def matched(self, expected: dict[str, int]) -> list[str]:
        """Topics with fewer subscribers than ``expected`` (topic -> count) says."""
        return [t for t, n in expected.items() if self.count_subscribers(t) < n]

    def unrecorded(self, topics: Iterable[str], recorder: str = "recorder") -> list[str]:
        """Topics with a publisher that node ``recorder`` does not subscribe to (yet)."""
        return [t for t in topics if self.count_publishers(t) > 0 and not any(
            info.node_name == recorder for info in self.get_subscriptions_info_by_topic(t))]


class LockstepClock:
    """The run's clock in lockstep: steps the graph through its node
    (:mod:`qf_lockstep.clock_side`).

    It starts once :meth:`attach` gave it its node and the executor that spins it.

    :param run: the run (its nodes are the participants).
    :param timeout: the barrier's shortest wait for a live participant [s; wall].
    :param max_speed: at most this many sim seconds per wall second; None: no cap.
    """

    def __init__(self, run: Run, timeout: float, max_speed: float | None = None) -> None:
        self.barrier = Barrier(participants(run.nodes), timeout)
        self.run = run
        self.expected = self.table(run.processes)
        self.max_speed = max_speed
        self.now_ns = 0
        self._wall0: float | None = None
        self.node: LockstepClockNode | None = None
        self.executor: RunExecutor | None = None
        self.stopping: Callable[[], bool] = lambda: False  # a stop request ends a hold
        self._recorder_back = False  # a restarted recorder is subscribing again
        self.live_expected = self.expected  # counted over the processes alive (restarts)
        self._counted: frozenset[str] = frozenset()  # the processes that table counts

    def attach(self, node: LockstepClockNode, executor: RunExecutor,
               stopping: Callable[[], bool]) -> None:
        """Publish through ``node``, spun by ``executor`` (which spins the monitor too), and
        tell the participants the subscribers table.

        :param stopping: whether a stop was requested (it ends a hold for a rejoin).
        """
        self.node, self.executor, self.stopping = node, executor, stopping
        self.publish_subscribers()

    def _attached(self) -> tuple[LockstepClockNode, RunExecutor]:
        if self.node is None or self.executor is None:
            raise RuntimeError("the lockstep clock has no node yet (attach)")
        return self.node, self.executor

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
        node, _ = self._attached()
        missing = sorted(set(self.barrier.participants) - self.barrier.announced)
        return missing + node.matched(self.expected)

    def advance(self, restarted: list[str] | None = None) -> list[str]:
        """One step: the plants integrate [t, t + h], then tick t + h.

        :param restarted: nodes (re)started since the last step: the step waits until
            they have announced themselves, at most :data:`REJOIN_TIMEOUT` wall seconds.
        :return: lines to print (participants declared dead or taken back).
        """
        node, _ = self._attached()
        if self._wall0 is None:
            self._wall0 = time.monotonic()
        if restarted or self._alive() != self._counted:
            self.publish_subscribers()  # without the subscribers that are gone
        self.barrier.expect_rejoin(restarted or [])
        if RECORDER_NODE in (restarted or []):
            self._recorder_back, node.recorder_ready = True, False
        lines = self._await_rejoin()
        stamp = self.now_ns + STEP_NS
        if self.run.one_phase:  # each process steps its plants on /clock, then ticks
            lines += self._phase(STEP_TICK_PHASE, stamp, node.publish_clock)
        else:
            lines += self._phase(STEP_PHASE, stamp, node.publish_step)
            lines += self._phase(TICK_PHASE, stamp, node.publish_clock)
        self.now_ns = stamp
        if self.max_speed is not None:
            ahead = self.now / self.max_speed - (time.monotonic() - self._wall0)
            if ahead > 0:
                time.sleep(ahead)
        return lines

    def publish_subscribers(self) -> None:
        """Tell participants how many subscriptions each topic has, counted over the
        processes alive now: a participant announces itself once its publishers have
        that many (:class:`qf_lockstep.node_side.LockstepParticipant`)."""
        node, _ = self._attached()
        self._counted = self._alive()
        self.live_expected = self.table(
            [p for p in self.run.processes if p.label in self._counted])
        node.publish_subscribers(self.live_expected)

    def table(self, processes: Iterable[proc.NodeProcess]) -> dict[str, int]:
        """Topic -> subscriptions over the nodes of ``processes`` and the run's monitor, as
        the nodes declare them (:func:`.subscriptions.lockstep_table`)."""
        return lockstep_table([p.nodes for p in processes], self.run.quads,
                              self.run.mission.formation_ids, self.run.one_phase)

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
        node, _ = self._attached()
        waiting = self.barrier.awaited()
        if self._recorder_back:  # not the topics it never records (the steps)
            topics = node.unrecorded(t for t in self.expected if t not in NOT_RECORDED)
            missing = [f"{len(topics)} topics"] if topics else []
            # and /clock matched with its reader: without a clock it records nothing
            if node.clock_readers() < self.live_expected.get(CLOCK_TOPIC, 0):
                missing.append(CLOCK_TOPIC)
            if not node.recorder_ready:  # its readers matched, its clock running
                missing.append("its announcement")
            self._recorder_back = bool(missing)
            waiting += [f"/recorder ({', '.join(missing)})"] if missing else []
        return waiting

    def _await_rejoin(self) -> list[str]:
        """Hold the clock until restarted participants announce themselves and a restarted
        recorder subscribes to every topic that has a publisher (or time out)."""
        node, executor = self._attached()
        if not self._awaited():
            return []
        start = sent = time.monotonic()
        while (waiting := self._awaited()) and not self.stopping():
            if time.monotonic() - start > REJOIN_TIMEOUT:
                self.barrier.rejoining.clear()
                self._recorder_back = False
                return [f"[lockstep t={self.now:.2f} s] {', '.join(waiting)}: restarted but "
                        f"not back after {REJOIN_TIMEOUT:g} s; the clock goes on without it"]
            executor.spin_once(0.02)
            # the time so far, for a restarted recorder (it stamps from it); only once the
            # participants are back: a node's first /clock fires its timers, and an
            # acknowledgement sent before its writer matched the clock's reader is lost
            if (self._recorder_back and not self.barrier.awaited()
                    and time.monotonic() - sent > RESEND_PERIOD):
                node.publish_clock(self.now_ns)
                sent = time.monotonic()
        lines = [f"[lockstep t={self.now:.2f} s] clock held {time.monotonic() - start:.1f} s "
                 "for restarted nodes to rejoin"] + node.events
        node.events.clear()
        return lines

    def _phase(self, phase: str, stamp: int, send: Callable[[int], None]) -> list[str]:
        node, executor = self._attached()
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
            executor.drain(0.01)
            if time.monotonic() - sent > RESEND_PERIOD:  # best-effort /clock readers
                send(stamp)
                sent = time.monotonic()
        lines += node.events
        node.events.clear()
        return lines
