"""A node's side of lockstep sim time (``run_mission.py --clock lockstep``).

The run's clock node (:class:`qf_lockstep.clock.LockstepClockNode`) is the clock; the
barrier it feeds is :mod:`qf_lockstep.clock_side`, the words both sides share
:mod:`qf_lockstep.protocol`.
One step of h = :data:`STEP` seconds from t_k, in two phases (one process per
node; the composed layouts fold them into one, see *Processes* below):

1. ``/lockstep/step`` (``rosgraph_msgs/Clock``, t_k + h): every plant integrates
   [t_k, t_k + h] with the control it holds, publishes odometry stamped
   t_k + h and acknowledges t_k + h.
2. ``/clock`` t_k + h: agents and ground stations run their timers of that tick
   (control on the odometry of that very stamp, commands, heartbeats) and
   acknowledge t_k + h from a timer created after all their other timers
   (rclpy runs one node's ready timers in creation order).

Acknowledgements are :class:`qf_interfaces.msg.LockstepAck` on ``/lockstep/ack``,
sent after everything of the step was published; the next message of the
clock is only sent when every live participant has acknowledged, so the data
of a step is in every reader's cache before the next step reaches it.

Before the first step, and after a restart until its first acknowledgement, a
participant announces itself (its clock's stamp, 0) on a wall-clock timer once
each of its inputs is matched with a publisher (a writer matched with the
recorder alone is not enough: the reader's side is what counts) and each of its
publishers is matched with as many subscriptions as the clock's table on
``/lockstep/subscribers`` lists for its topic. So the clock never starts into a
graph that would lose first messages, and a restarted node's first messages
reach every subscriber, the recorder included (a restarted agent that announced
before it had discovered the recorder left its first controls out of the bag).

Processes
---------

In a lockstep run every node would otherwise subscribe to ``/clock`` (rclpy's
time source), every plant to ``/lockstep/step``, and every participant would
send its own acknowledgement: with 49 quadcopters that is 105 ``/clock``
samples, 49 step samples and 105 acknowledgements per 10 ms step, each one a
DDS delivery and a Python callback, and the monitor's share of it is serial.
So the barrier's participant is the process: every process of the run has one
:class:`ProcessLockstep` (a container's nodes share it, a node alone has its own,
:class:`qf_lockstep.node_clock.HostClockNode`), and no node has a lockstep branch
of its own: a plant's step is the same call on the wall clock and in lockstep.

- One ``/clock`` subscription drives the sim clock of every node of the process
  (the first node's time source; the others' clocks are attached to it).
- The plants of the process step in the order they were built, each after
  taking what waits on its inputs (its control): the shared subscription
  belongs to one node, and rclpy's executor visits nodes in no set order.
- **One phase** (``plants_step_on_clock``: every quadcopter's plant and agent
  share a process, the composed layouts): the plants step on ``/clock`` t_k + h
  itself, before the process's clock shows t_k + h; their odometry is handed to
  the agents beside them (:mod:`qf_ros.handoff`), then the tick's timers run.
  The step needs no message and no round trip of its own.
- **Two phases** (one process per node): a plant's agent is in another process,
  so the plants step on ``/lockstep/step`` and the clock waits for them before
  ``/clock``, as in the numbered protocol above.
- One acknowledgement per phase and process, sent when the last member of the
  phase has acknowledged (with one phase, the plants are members of the tick):
  it names the first member in ``node`` and the others in ``nodes``. It still
  goes out after everything of the step was published.

Nodes keep their names, parameters (``use_sim_time`` stays true) and topics;
announcements before the first step stay per node.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Final

from builtin_interfaces.msg import Time
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rosgraph_msgs.msg import Clock as ClockMessage

from qf_core.stamps import nanoseconds
from qf_interfaces.msg import LockstepAck, LockstepSubscribers
from qf_ros.executor import take_and_run
from qf_ros.rclpy_internals import clock_subscription, follow_time_source

from .inbox import Handler, StepInbox
from .protocol import ACK_TOPIC, STEP, STEP_TOPIC, SUBSCRIBERS_TOPIC, TICK_PHASE

ANNOUNCE_PERIOD: Final = 0.2  # [s; wall] between two announcements before the first step
UNMATCHED_WARN_AFTER: Final = 150  # periods (30 s) until unmatched inputs are logged
LOCKSTEP_QOS: Final = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE)
"""Acknowledgements and steps: reliable, deep enough for every participant's ack."""
SUBSCRIBERS_QOS: Final = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""The subscription table: latched, so a node started (or restarted) later still gets it."""


def process_lockstep(node: Node) -> ProcessLockstep:
    """The :class:`ProcessLockstep` of ``node``'s process
    (:class:`qf_lockstep.node_clock.HostClockNode` has one)."""
    shared = getattr(node, "process_lockstep", None)
    if not isinstance(shared, ProcessLockstep):
        raise TypeError(f"{node.get_fully_qualified_name()}: a lockstep node must be a "
                        "HostClockNode (qf_lockstep.node_clock)")
    return shared


class LockstepParticipant:
    """Announce a node to the lockstep clock and acknowledge its steps.

    :param node: the participant.
    :param inputs: subscriptions that must be matched with a publisher before the
        node announces itself (the inputs whose first message it may not miss).
    :param phase: :data:`STEP_PHASE` for a plant (it acknowledges ``/lockstep/step``),
        :data:`TICK_PHASE` for agents and stations (``/clock``); the acknowledgements
        of a process's phase go out as one (:class:`ProcessLockstep`).
    """

    def __init__(self, node: Node, inputs: list[Subscription], phase: str = TICK_PHASE) -> None:
        self._node = node
        self._name = node.get_fully_qualified_name()
        self._phase = phase
        self._shared = process_lockstep(node)
        self._shared.join(node, phase)
        self._pub = node.create_publisher(LockstepAck, ACK_TOPIC, LOCKSTEP_QOS)
        self._inputs = inputs
        self._subscribers: dict[str, int] | None = None  # the clock's table, once received
        self._table_sub: Subscription | None = node.create_subscription(
            LockstepSubscribers, SUBSCRIBERS_TOPIC, self._on_table, SUBSCRIBERS_QOS)
        self._acked = False
        self._silent = 0  # announcement periods with an input still unmatched
        self._announcer = node.create_timer(ANNOUNCE_PERIOD, self._announce,
                                            clock=Clock(clock_type=ClockType.STEADY_TIME))

    def ack(self, stamp: Time) -> None:
        """Step ``stamp`` is done: everything of it has been published."""
        self._shared.ack(self._name, self._phase, stamp)
        if not self._acked:
            self._acked = True
            self._announcer.cancel()
            if self._table_sub is not None:  # needed again only by a restarted node
                self._node.destroy_subscription(self._table_sub)
                self._table_sub = None

    def _on_table(self, msg: LockstepSubscribers) -> None:
        self._subscribers = dict(zip(msg.topics, (int(c) for c in msg.counts)))

    def unmatched(self) -> list[str]:
        """What keeps the node from announcing itself: inputs without a publisher,
        publishers with fewer subscriptions than the clock's table lists, no clock."""
        unmatched = [s.topic_name for s in self._inputs if s.get_publisher_count() == 0]
        # its own writer (announcements) and the process's (acknowledgements): an
        # acknowledgement the clock's reader has not matched yet would be lost
        if self._pub.get_subscription_count() == 0 or not self._shared.clock_listens():
            unmatched.append(f"{ACK_TOPIC} (no clock listening)")
        if self._subscribers is None:
            return unmatched + [f"{SUBSCRIBERS_TOPIC} (no table yet)"]
        for pub in self._node.publishers:
            wanted = self._subscribers.get(pub.topic_name, 0)
            if pub.get_subscription_count() < wanted:
                unmatched.append(f"{pub.topic_name} ({pub.get_subscription_count()} of "
                                 f"{wanted} subscriptions)")
        return unmatched

    def _announce(self) -> None:
        if self._acked:
            return
        unmatched = self.unmatched()
        if unmatched:
            self._silent += 1
            if self._silent == UNMATCHED_WARN_AFTER:  # one call site, always a warning
                self._node.get_logger().warning(
                    f"{self._name}: not announced to the lockstep clock after "
                    f"{UNMATCHED_WARN_AFTER * ANNOUNCE_PERIOD:g} s, not matched yet: "
                    f"{', '.join(unmatched)}")
            return
        self._pub.publish(LockstepAck(node=self._name,
                                      stamp=self._node.get_clock().now().to_msg()))


def input_callback(node: Node, inbox: StepInbox | None, rank: int,
                   handler: Handler) -> Callable[[Any], None]:
    """A subscription callback that calls ``handler(msg, arrival time [s])``.

    Without an inbox (wall clock) at once, with the node clock's time; in lockstep
    at the tick after the message's ``header.stamp``, with the stamp as arrival
    time (:meth:`StepInbox.release`, which the node calls at each of its ticks).

    :param rank: the topic's rank among the node's inputs (ties of one stamp).
    """
    if inbox is None:
        return lambda msg: handler(msg, node.get_clock().now().nanoseconds * 1e-9)
    return lambda msg: inbox.hold(nanoseconds(msg.header.stamp), rank, handler, msg)


class NodeInputs:
    """A node's input subscriptions on the wall clock or in lockstep, in one place.

    :meth:`callback` wraps a handler (:func:`input_callback`), :meth:`release`
    hands over what is held at each of the node's ticks, and :meth:`take_part`
    makes the node a lockstep participant that acknowledges every tick from a
    timer it creates last (after the node's other timers). On the wall clock
    all three do nothing more than call the handler at once.

    :param node: the node the inputs belong to.
    :param lockstep: whether the node runs in lockstep.
    """

    def __init__(self, node: Node, lockstep: bool) -> None:
        self._node = node
        self.inbox = StepInbox() if lockstep else None
        self._participant: LockstepParticipant | None = None

    def callback(self, rank: int, handler: Handler) -> Callable[[Any], None]:
        return input_callback(self._node, self.inbox, rank, handler)

    def release(self) -> None:
        if self.inbox is not None:
            self.inbox.release(self._node.get_clock().now().nanoseconds)

    def take_part(self, inputs: list[Subscription]) -> None:
        """In lockstep: announce once ``inputs`` are matched, then acknowledge every tick."""
        if self.inbox is None:
            return
        self._participant = LockstepParticipant(self._node, inputs)
        self._node.create_timer(STEP, self._ack)

    def _ack(self) -> None:
        assert self._participant is not None
        self._participant.ack(self._node.get_clock().now().to_msg())


class ProcessLockstep:
    """The process's participant: one ``/clock`` subscription, its plants' steps in a
    fixed order, one acknowledgement per phase.

    :param plants_step_on_clock: one phase per step (every plant's agent is in this
        process): the plants step on ``/clock`` before the clock moves; else on
        ``/lockstep/step``.
    """

    def __init__(self, plants_step_on_clock: bool = False) -> None:
        self.plants_step_on_clock = plants_step_on_clock
        self._clock_host: Node | None = None
        self._step_sub: Subscription | None = None
        self._step_handlers: list[tuple[Callable[[ClockMessage], None], list[Subscription]]] = []
        self._ack_pub: Publisher | None = None
        self._members: dict[str, list[str]] = {}  # phase -> participant names, in join order
        self._pending: dict[tuple[str, int], set[str]] = {}  # (phase, stamp) -> acknowledged

    def share_clock(self, node: Node) -> None:
        """Drive ``node``'s sim clock from the process's one ``/clock`` subscription.

        The first sim-time node keeps its time source's subscription; every later
        one drops its own and has its clock attached to that time source
        (:func:`qf_ros.rclpy_internals.follow_time_source`). With one phase, that
        subscription steps the plants before it sets the time.
        """
        if not node.get_parameter("use_sim_time").value:
            return
        if self._clock_host is None:
            self._clock_host = node
            if self.plants_step_on_clock:
                subscription = clock_subscription(node)
                set_time = subscription.callback

                def step_then_tick(msg: ClockMessage) -> None:
                    self._on_step(msg)  # the plants reach t_k + h, their odometry handed over
                    set_time(msg)  # then the nodes' timers of the tick t_k + h run
                subscription.callback = step_then_tick
            return
        follow_time_source(self._clock_host, node)

    def subscribe_steps(self, node: Node, handler: Callable[[ClockMessage], None],
                        inputs: list[Subscription]) -> None:
        """Call ``handler`` at every step (``/clock`` or ``/lockstep/step``, the process's
        phases), after earlier handlers and after the callbacks of every message
        waiting on ``inputs``."""
        self._step_handlers.append((handler, inputs))
        if self._step_sub is None and not self.plants_step_on_clock:
            self._step_sub = node.create_subscription(ClockMessage, STEP_TOPIC, self._on_step,
                                                      LOCKSTEP_QOS)

    def join(self, node: Node, phase: str) -> None:
        """``node`` acknowledges ``phase`` (:data:`STEP_PHASE` or :data:`TICK_PHASE`)
        through :meth:`ack`; with one phase, a plant's step is part of the tick."""
        if self.plants_step_on_clock:
            phase = TICK_PHASE
        self._members.setdefault(phase, []).append(node.get_fully_qualified_name())
        if self._ack_pub is None:
            self._ack_pub = node.create_publisher(LockstepAck, ACK_TOPIC, LOCKSTEP_QOS)

    def clock_listens(self) -> bool:
        """Whether the process's acknowledgements reach a clock (their writer is matched)."""
        return self._ack_pub is not None and self._ack_pub.get_subscription_count() > 0

    def ack(self, name: str, phase: str, stamp: Time) -> None:
        """``name`` is done with ``phase`` of step ``stamp``; the last member sends for all."""
        if self.plants_step_on_clock:
            phase = TICK_PHASE
        stamp_ns = nanoseconds(stamp)
        done = self._pending.setdefault((phase, stamp_ns), set())
        done.add(name)
        members = self._members[phase]
        if len(done) < len(members):
            return
        assert self._ack_pub is not None
        first, *rest = members
        self._ack_pub.publish(LockstepAck(node=first, nodes=rest, stamp=stamp))
        # a repeated step (the clock resends) is acknowledged again by all members
        for key in [k for k in self._pending if k[0] == phase and k[1] <= stamp_ns]:
            del self._pending[key]

    def _on_step(self, msg: ClockMessage) -> None:
        for handler, inputs in self._step_handlers:
            for sub in inputs:
                while take_and_run(sub):  # every waiting message, as an executor would
                    pass
            handler(msg)
