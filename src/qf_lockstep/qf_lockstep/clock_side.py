"""The clock side of lockstep sim time: who must acknowledge what (pure, no rclpy).

The run's clock node (:class:`qf_lockstep.clock.LockstepClockNode`) publishes the
steps and ticks (:mod:`qf_lockstep.node_side`) and feeds a :class:`Barrier` with the
acknowledgements it receives; the barrier says when the next message may go out. A
participant that does not acknowledge within the timeout is declared dead and no
longer waited for; any acknowledgement or announcement from it takes it back in. A
participant whose process has exited (killed, crashed) is declared dead at once,
so a killed node costs the run nothing and never stalls it. A participant the run
restarts is expected back (:meth:`Barrier.expect_rejoin`): the clock waits for its
announcement before the next step, so it rejoins at the same sim time whatever the
machine's load made its start-up cost in wall time.

The timeout is a floor: a live process that is merely slow is not dead. On a
loaded machine (or with a large fleet on few cores) a phase can take seconds of
wall time; declaring a slow node dead let the clock run on without it, which
broke determinism and, with 49 quadcopters, made the stations see sim-time gaps
larger than their heartbeat timeout, so they suspended and resumed forever and
nothing flew. So the wait for a live participant is
``max(timeout, PACE_FACTOR x`` the median wall time of the last
:data:`PACE_WINDOW` phases ``)``: it follows the run's own pace, up to
:data:`FIRST_WAIT` (and is that before the first phase is complete).
"""

from __future__ import annotations

import statistics
from collections import deque
from collections.abc import Callable, Collection, Container, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Final, Protocol, TypeVar

from qf_core.names import quad_topic, station_status_topic
from qf_core.node_kinds import QUADCOPTER_KINDS, NodeKind

from .protocol import CLOCK_TOPIC, STEP_PHASE, STEP_TICK_PHASE, STEP_TOPIC, TICK_PHASE

PHASE_KINDS: Final = {STEP_PHASE: (NodeKind.PLANT,),
                      TICK_PHASE: (NodeKind.AGENT, NodeKind.GROUND_STATION),
                      STEP_TICK_PHASE: (NodeKind.PLANT, NodeKind.AGENT, NodeKind.GROUND_STATION)}
PACE_WINDOW: Final = 50  # phases whose wall time sets the pace
PACE_FACTOR: Final = 50.0  # a live participant is dead after this many typical phases
FIRST_WAIT: Final = 60.0  # [s; wall] the longest wait for a live participant, and the first


@dataclass
class Barrier:
    """Acknowledgements of one phase of one step.

    :param participants: node name -> kind (``plant``, ``agent``, ``ground_station``).
    :param timeout: shortest wait for a live participant's acknowledgement before it
        is declared dead [s; wall]; the wait grows with the run's pace
        (:attr:`wait`).
    """

    participants: dict[str, NodeKind]
    timeout: float
    announced: set[str] = field(default_factory=set)
    dead: set[str] = field(default_factory=set)
    waiting: set[str] = field(default_factory=set)
    expected_ns: int = -1
    began: float = 0.0
    pace: deque[float] = field(default_factory=lambda: deque(maxlen=PACE_WINDOW))
    rejoining: set[str] = field(default_factory=set)  #: restarted, not announced since
    joining: dict[str, NodeKind] = field(default_factory=dict)  #: started mid-run, not acked yet

    @property
    def wait(self) -> float:
        """How long a live participant may stay silent in one phase [s; wall].

        ``max(timeout, min(FIRST_WAIT, PACE_FACTOR * median(wall time of the last
        PACE_WINDOW phases)))``; before any phase completed, :data:`FIRST_WAIT`: the
        first steps of a large fleet in few processes take seconds. A hung process
        costs the run at most :data:`FIRST_WAIT` (or ``timeout``, if longer).
        """
        if not self.pace:
            return max(self.timeout, FIRST_WAIT)
        return max(self.timeout, min(FIRST_WAIT, PACE_FACTOR * statistics.median(self.pace)))


    def expect_rejoin(self, names: Iterable[str]) -> None:
        """These participants were restarted: wait for their announcement (:meth:`awaited`)."""
        for name in names:
            if name in self.participants:
                self.announced.discard(name)
                self.rejoining.add(name)

    def awaited(self) -> list[str]:
        """Restarted participants that have not announced themselves yet."""
        self.rejoining -= self.announced
        return sorted(self.rejoining)

    @property
    def all_announced(self) -> bool:
        return self.announced >= set(self.participants)

    def on_ack(self, node: str, stamp_ns: int) -> str | None:
        """Take an acknowledgement (or announcement) of ``node`` for ``stamp_ns`` [ns].

        :return: a line to log when it takes a dead participant back, else None.
        """
        if node in self.joining:  # a node started during the run: waited for from now on
            self.participants[node] = self.joining.pop(node)
        if node not in self.participants:
            return None
        self.announced.add(node)
        if stamp_ns == self.expected_ns:
            self.waiting.discard(node)
        if node in self.dead:
            self.dead.discard(node)
            return f"{node} acknowledges again: taken back into the lockstep barrier"
        return None

    def expect(self, node: str, kind: NodeKind) -> None:
        """A node started during the run (``qf_fleet.py add-quad``) takes part from its
        first acknowledgement on, so its start-up never holds the clock."""
        self.joining[node] = kind

    def begin(self, phase: str, stamp_ns: int, wall: float) -> None:
        """A phase's message for ``stamp_ns`` [ns] went out at ``wall`` [s]."""
        kinds = PHASE_KINDS[phase]
        self.waiting = {n for n, k in self.participants.items()
                        if k in kinds and n not in self.dead}
        self.expected_ns, self.began = stamp_ns, wall

    def complete(self, wall: float,
                 exited: Collection[str] = ()) -> tuple[bool, list[str]]:
        """Whether the phase is over at ``wall`` [s], and who was declared dead now.

        :param exited: participants whose process has exited: dead at once.
        """
        gone = sorted(self.waiting.intersection(exited))
        self.dead.update(gone)
        self.waiting.difference_update(gone)
        if not self.waiting:
            if not gone:
                self.pace.append(wall - self.began)
            return True, gone
        if wall - self.began < self.wait:
            return False, gone
        late = sorted(self.waiting)
        self.dead.update(late)
        self.waiting.clear()
        return True, gone + late


class RunNode(Protocol):
    """One node of a run as the clock sees it (the bring-up's ``NodeSpec`` is one)."""

    @property
    def kind(self) -> NodeKind: ...

    @property
    def formation(self) -> int:
        """Its formation (0: none, the recorder)."""

    @property
    def agent(self) -> int:
        """Its quadcopter (0: none, a station or the recorder)."""

    @property
    def name(self) -> str:
        """The full node name, e.g. ``/formation1/quad2/agent``."""


N = TypeVar("N", bound=RunNode)


def participants(nodes: Iterable[RunNode]) -> dict[str, NodeKind]:
    """Node name -> kind of every node that takes part in the barrier (not the recorder)."""
    kinds = (*QUADCOPTER_KINDS, NodeKind.GROUND_STATION)
    return {n.name: n.kind for n in nodes if n.kind in kinds}


QUAD_TOPICS: Final = ("odom", "control", "uplink", "status", "relay")
"""A quadcopter's topics (:func:`qf_core.names.quad_topic`) whose subscribers the clock counts."""


def lockstep_topics(nodes: Iterable[RunNode]) -> list[str]:
    """The topics whose subscriptions the clock counts, besides its own two: the
    :data:`QUAD_TOPICS` of every quadcopter with a node among ``nodes``, and the
    heartbeat of every station among them. What participants publish elsewhere (markers,
    ``/tf``) is not waited for."""
    quads = sorted({(n.formation, n.agent) for n in nodes if n.kind in QUADCOPTER_KINDS})
    stations = sorted(n.formation for n in nodes if n.kind == NodeKind.GROUND_STATION)
    return ([quad_topic(f, i, leaf) for f, i in quads for leaf in QUAD_TOPICS]
            + [station_status_topic(f) for f in stations])


def plants_step_on_clock(processes: Iterable[Sequence[RunNode]]) -> bool:
    """Whether a step is one phase (:data:`STEP_TICK_PHASE`): every quadcopter's plant
    and agent are in one process, which steps the plant before the agent ticks; else
    (one process per node) the plants step on ``/lockstep/step`` first."""
    for process in processes:
        kinds: dict[tuple[int, int], set[NodeKind]] = {}
        for n in process:
            if n.kind in QUADCOPTER_KINDS:
                kinds.setdefault((n.formation, n.agent), set()).add(n.kind)
        if any(len(both) < len(QUADCOPTER_KINDS) for both in kinds.values()):
            return False
    return True


def expected_subscribers(processes: Sequence[Sequence[N]],
                         subscribes: Callable[[N], Container[str]],
                         others: Iterable[Container[str]] = (),
                         one_phase: bool = False) -> dict[str, int]:
    """Topic -> how many subscribers it has once the graph is up (the recorder included).

    The clock starts only when every count is reached, so no first message of a
    step is lost to a subscriber that was not matched yet; participants announce
    themselves only once their publishers reach these counts (the table on
    ``/lockstep/subscribers``). Only the given nodes count, and ``others``: after a
    crash the table is made again from the nodes still alive, so a restarted node
    does not wait for a subscriber that is gone.

    Each count is the number of subscribers that declare the topic: nothing here
    knows who hears what. ``/clock`` and the steps are the protocol's own: a process
    subscribes to them once for all its nodes
    (:class:`qf_lockstep.node_side.ProcessLockstep`), to ``/clock`` always (every node
    of a lockstep run is on sim time), to the steps when it hosts a participant of
    the step phase (a plant) and the run has two phases.

    :param processes: the nodes of each process.
    :param subscribes: what a node subscribes to, as its kind declares it
        (``topic in subscribes(node)``; the bring-up's :mod:`qf_bringup.subscriptions`).
    :param others: what subscribers that are not among the nodes declare (the run's
        monitor).
    :param one_phase: the plants step on ``/clock`` (:func:`plants_step_on_clock`).
    """
    nodes = [n for process in processes for n in process]
    readers = [*(subscribes(n) for n in nodes), *others]
    expected: dict[str, int] = {CLOCK_TOPIC: len(processes)}
    if not one_phase:
        expected[STEP_TOPIC] = sum(any(n.kind in PHASE_KINDS[STEP_PHASE] for n in process)
                                   for process in processes)
    for topic in lockstep_topics(nodes):
        expected[topic] = sum(topic in reader for reader in readers)
    return expected
