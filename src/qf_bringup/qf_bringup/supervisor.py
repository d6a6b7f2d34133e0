"""The run's processes that die: respawned with backoff and limit, or dead for good.

:class:`Supervisor` looks at the run's processes once per loop of the entry script:
one found exited that nobody killed on purpose is respawned after a backoff, at
most a number of times (the decisions are the crash book's, :mod:`.crashes`); a
recorder that exits on a full disk stays stopped. A restarted process gets the
parameters to start again from where it was (:func:`prepare_restart`), and its
nodes are handed to the lockstep clock to wait for (:meth:`Supervisor.take_rejoining`).
The fault injection (:mod:`.fault_injection`) kills and restarts through it too.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from pathlib import Path
from typing import Protocol

from qf_bag.errors import DISK_FULL_EXIT
from qf_core.node_kinds import QUADCOPTER_KINDS, NodeKind
from qf_mission import Mission

from . import processes as proc
from .crashes import CrashBook
from .monitor import MissionMonitor, Seen
from .node_spec import NodeSpec

RECORDER_STOPS: dict[int, str] = {DISK_FULL_EXIT: "disk full"}
"""Exit statuses of the recorder that mean it stopped for good (no respawn), and why."""
DISK_FULL = RECORDER_STOPS[DISK_FULL_EXIT]


class RunProcesses(Protocol):
    """What the supervisor and the fault injection use of a run (:class:`~.run.Run`)."""

    mission: Mission
    processes: list[proc.NodeProcess]
    quads: list[tuple[int, int]]  # (formation, agent) of every quadcopter flying
    log_dir: Path
    env: dict[str, str]

    def node(self, kind: NodeKind, formation: int = 0, agent: int = 0) -> NodeSpec:
        """The node of that kind, formation and quadcopter."""

    def process(self, kind: NodeKind, formation: int = 0, agent: int = 0) -> proc.NodeProcess:
        """The process that hosts that node."""


class Supervisor:
    """Respawns what dies unexpectedly and restarts what a fault asks for.

    :param run: the run whose processes it watches.
    :param respawn_limit: respawns per process that dies unexpectedly (:mod:`.crashes`).
    """

    def __init__(self, run: RunProcesses, respawn_limit: int) -> None:
        self.run = run
        self.crashes = CrashBook(respawn_limit)
        self.rejoining: set[str] = set()  # restarted nodes, for the lockstep clock

    def supervise(self, monitor: MissionMonitor, wall: float) -> list[str]:
        """Respawn what died unexpectedly, with backoff and limit (:mod:`.crashes`).

        :param wall: now [s; monotonic wall clock of this script].
        :return: lines to print.
        """
        lines = []
        for p in self.run.processes:
            if (p.popen is not None and not p.running
                    and not self.crashes.expected_dead(p.label)):
                code = p.popen.returncode
                why = RECORDER_STOPS.get(code) if p.kind == NodeKind.RECORDER else None
                lines.append(self.crashes.on_exit(p.label, code, wall, why).line + hosted(p))
        for label in self.crashes.due_now(wall):
            p = next(q for q in self.run.processes if q.label == label)
            self.restart(p, monitor)
            lines.append(f"[respawn] {label} started again")
        return lines

    def restart(self, process: proc.NodeProcess, monitor: MissionMonitor) -> None:
        """Start a dead process again (:func:`prepare_restart`)."""
        prepare_restart(process, monitor.agents)
        proc.start(process, self.run.log_dir, self.run.env)
        self.crashes.on_restart(process.label)
        self.rejoining.update(n.name for n in process.nodes)

    def take_rejoining(self) -> list[str]:
        """Nodes restarted since the last call (the lockstep clock waits for them)."""
        names, self.rejoining = sorted(self.rejoining), set()
        return names

    @property
    def disk_full(self) -> bool:
        """Whether the recorder stopped because the bag's disk is full."""
        return self.crashes.stopped.get(self.run.process(NodeKind.RECORDER).label) == DISK_FULL

    def lost_quads(self, restarting: Collection[str]) -> set[int]:
        """Quadcopters whose agent or plant is dead for good (killed without a restart, or
        given up on): they cannot finish in their slots.

        :param restarting: the processes a fault will restart (not lost).
        """
        dead = (self.crashes.killed | self.crashes.given_up) - set(restarting)
        return {a for f, a in self.run.quads
                if any(self.run.process(k, f, a).label in dead for k in QUADCOPTER_KINDS)}


def hosted(process: proc.NodeProcess) -> str:
    """``" with every node it hosts: ..."`` for a composed process, else ``""``."""
    if len(process.nodes) == 1:
        return ""
    return f" with every node it hosts: {', '.join(n.name for n in process.nodes)}"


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
