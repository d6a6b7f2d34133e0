"""The run's lockstep clock: it steps the graph through its node ``/qf_lockstep_clock``.

:class:`LockstepClockNode` publishes ``/clock``, ``/lockstep/step`` and the
subscribers table and hands the acknowledgements to the barrier
(:mod:`qf_lockstep.clock_side`) as they arrive; :class:`LockstepClock` runs the
phases of each step (:mod:`qf_lockstep.node_side` has the protocol). It knows the
run only as a :class:`LockstepRun`: its processes and their nodes, whether a step
has one phase, and the table of subscription counts the nodes declare, so it
imports nothing of the bring-up (``qf_bringup.run.Run`` is one).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence
from typing import Any, Final, Protocol

from rosgraph_msgs.msg import Clock

from qf_core.stamps import nanoseconds, time_of
from qf_interfaces.msg import LockstepAck, LockstepSubscribers
from qf_ros.run_executor import CountingNode, RunExecutor

from .clock_side import Barrier, RunNode, participants
from .node_side import LOCKSTEP_QOS, SUBSCRIBERS_QOS
from .protocol import (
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

REJOIN_TIMEOUT: Final = 60.0  # [s; wall] longest hold of the clock for a restarted node
RESEND_PERIOD: Final = 0.25  # [s; wall] a step or tick not acknowledged by then is sent again
EXIT_CHECK_AFTER: Final = 0.05  # [s; wall] a phase waits this long before it looks for exits
CLOCK_NODE: Final = "qf_lockstep_clock"  # the node that publishes /clock in a lockstep run


class RunProcess(Protocol):
    """One process of a run as the clock sees it (the bring-up's ``NodeProcess`` is one)."""

    @property
    def label(self) -> str: ...

    @property
    def nodes(self) -> Sequence[RunNode]: ...

    @property
    def popen(self) -> Any:
        """Its ``subprocess.Popen`` once started, else None."""


class LockstepRun(Protocol):
    """What the clock needs of a run (the bring-up's ``Run`` is one)."""

    @property
    def nodes(self) -> Sequence[RunNode]: ...

    @property
    def processes(self) -> Sequence[RunProcess]:
        """Every process, those started during the run (a quadcopter taken in) too."""

    @property
    def one_phase(self) -> bool:
        """The plants step on ``/clock`` (:func:`.clock_side.plants_step_on_clock`)."""

    def lockstep_table(self, processes: Iterable[Any]) -> dict[str, int]:
        """Topic -> subscriptions the nodes of ``processes`` (among :attr:`processes`)
        and the run's own readers declare (:func:`.clock_side.expected_subscribers`)."""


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
    :param not_recorded: topics the recorder never records: a restarted recorder is
        not waited for on them.
    :param max_speed: at most this many sim seconds per wall second; None: no cap.
    """

    def __init__(self, run: LockstepRun, timeout: float, not_recorded: Iterable[str] = (),
                 max_speed: float | None = None) -> None:
        self.barrier = Barrier(participants(run.nodes), timeout)
        self.run = run
        self.not_recorded = frozenset(not_recorded)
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

    def table(self, processes: Iterable[RunProcess]) -> dict[str, int]:
        """Topic -> subscriptions over the nodes of ``processes``, as the run counts them
        (:meth:`LockstepRun.lockstep_table`)."""
        return self.run.lockstep_table(processes)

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
            topics = node.unrecorded(t for t in self.expected if t not in self.not_recorded)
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
