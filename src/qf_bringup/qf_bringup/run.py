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
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from qf_agent.settings import AgentSettings
from qf_core.node_kinds import NodeKind
from qf_core.signing import agent_holder, write_key_pair, write_run_keys
from qf_core.vocabulary import RunClock
from qf_lockstep.clock_side import Barrier, plants_step_on_clock
from qf_mission import Mission, relay_neighbours
from qf_mission.fault_events import FaultEvent
from qf_ros.bootstrap import ignore_stop_signals

from . import processes as proc
from .crashes import DEFAULT_RESPAWN_LIMIT
from .fault_injection import FaultInjection, OtherFault
from .node_spec import NodeSpec
from .subscriptions import lockstep_table
from .supervisor import Supervisor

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

    def lockstep_table(self, processes: Iterable[proc.NodeProcess]) -> dict[str, int]:
        """Topic -> subscriptions over the nodes of ``processes`` and the run's monitor, as
        the nodes declare them (:func:`.subscriptions.lockstep_table`): the lockstep
        clock's table."""
        return lockstep_table([p.nodes for p in processes], self.quads,
                              self.mission.formation_ids, self.one_phase)

    @property
    def lost_quads(self) -> set[int]:
        """Quadcopters whose agent or plant is dead for good (killed without a restart to
        come, or given up on): they cannot finish in their slots."""
        return self.supervisor.lost_quads(self.faults.restarting())
