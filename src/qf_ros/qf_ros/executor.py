"""A single-threaded executor without rclpy's per-wake Python overhead.

rclpy's SingleThreadedExecutor rebuilds its wait set in Python at every
wake-up: every entity of every node is filtered, entered into an
``ExitStack`` and added one by one, and every callback runs as a ``Task``
coroutine that triggers the executor's guard condition three times, which
wakes the next wait at once. In a container of four quadcopters on sim time
that machinery was about a third of the process's CPU (py-spy, paper
scenario in lockstep), more than the control laws and the plant together.

:class:`LeanExecutor` runs the same callbacks in the same order: after one
wait, node by node in the executor's order of its nodes (rclpy's, a set), the
node's ready timers in creation order, then its ready subscriptions in
creation order (one message each), then its ready services. Lockstep relies
on that order (:mod:`qf_lockstep.node_side`), so trajectories are the same as
with rclpy's executor. A timer of the wall clock (steady, system, or ROS time
without sim time) that is due within :data:`TIMER_SLACK` of a wake-up is run in
that wake-up, as if it were ready: the 100 Hz timers of a container's plants and
agents, started milliseconds apart, then share one wake-up per period instead of
one each (rcl keeps a timer's phase when it is called early: its next call is its
last due time plus its period). Timers of sim time are never run early, so
lockstep keeps its order. Its wait set is built with a few C calls per entity and
destroyed before the callbacks run, while the context is held: a wait set
kept across calls outlived the context at exit and crashed the interpreter.
What it waits on (the entities' handles, in that order) is kept between waits
and made again only when a node's entities change (``entities_version``,
:class:`qf_ros.lean_node.LeanNode`); services are waited on every
:data:`SERVICE_PERIOD` only. With 8 nodes of 6 subscriptions each, one wake-up
cost about 380 µs of CPU before, 160 µs of it in ``rcl_wait`` over the 56
parameter services.
Action servers (a station's) are waited on with the services; their requests are
run at once (a goal's callbacks do not wait). What it does not do itself (clients,
other waitables, guard conditions of a node, tasks, coroutine callbacks) it hands to
rclpy's own ``spin_once``, so nothing is lost, only not sped up.
"""

from __future__ import annotations

import contextlib
import inspect
import time
from collections.abc import Callable
from typing import Any, Final

from rclpy.action import ActionServer
from rclpy.clock_type import ClockType
from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, ShutdownException, SingleThreadedExecutor

from .handoff import ProcessHandoff
from .rclpy_internals import RCLError, WaitSet, takes_message_only

__all__ = ["SERVICE_PERIOD", "TIMER_SLACK", "LeanExecutor", "take_and_run"]


SERVICE_PERIOD: Final = 0.05
"""[s; wall] between two waits that include the nodes' services."""

TIMER_SLACK: Final = 0.001
"""[s] a wall-clock timer due within this of a wake-up runs in it (:class:`LeanExecutor`)."""
_TIMER_SLACK_NS: Final = int(TIMER_SLACK * 1e9)


class LeanExecutor(SingleThreadedExecutor):
    """rclpy's SingleThreadedExecutor, with the wait set built in a few C calls.

    ``spin``, ``spin_once``, ``add_node`` and ``shutdown`` behave as in rclpy.

    :param handoff: the process's local hand-off (:mod:`qf_ros.handoff`): what a
        callback published to the process's own subscriptions runs right after it.
    """

    def __init__(self, *args: Any, handoff: ProcessHandoff | None = None,
                 **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.handoff = handoff
        self._aligned: set[int] = set()  # wall timers in phase (_WallTimers)
        self._after: Callable[[], object] = (handoff.drain if handoff is not None
                                            else _nothing)

    def spin_once(self, timeout_sec: float | None = None) -> None:
        nodes = self.get_nodes()
        if self.handoff is not None:
            self.handoff.drain()  # what was published outside a callback
            self.handoff.recount()
        pending = any(not task.done() for task, _, _ in self._tasks)  # rclpy drops done ones late
        plan = None if pending else self._plan_for(nodes)
        if plan is None:
            super().spin_once(timeout_sec)  # what only rclpy's machinery can run
            self._after()
            return
        with contextlib.suppress(ShutdownException):  # shut down while waiting: as rclpy
            self._wait_and_run(plan, timeout_sec)

    def _plan_for(self, nodes: list[Any]) -> _Plan | None:
        """The wait plan of ``nodes``, made again only when their entities changed;
        None when a node has an entity only rclpy's machinery runs."""
        key = tuple((id(node), getattr(node, "entities_version", None)) for node in nodes)
        if self.handoff is not None:  # what only the hand-off reaches is not waited on
            key += ((0, self.handoff.version),)
        plan: _Plan | None = getattr(self, "_plan", None)
        if plan is not None and plan.key == key and None not in (v for _, v in key):
            return plan
        if not all(_lean(node) for node in nodes):
            return None
        quiet = self.handoff.quiet if self.handoff is not None else frozenset()
        plan = self._plan = _Plan(key, nodes, quiet, self._aligned, self._run_waitable)
        return plan

    def _wait_and_run(self, plan: _Plan, timeout_sec: float | None) -> None:
        # Services (7 parameter services per node: most of a container's entities) are
        # waited on every SERVICE_PERIOD only; rcl_wait's cost grows with the entities
        # in it, and a parameter call may wait 50 ms where a control step may not.
        now = time.monotonic()
        with_services = now - self._services_at >= SERVICE_PERIOD
        if with_services:
            self._services_at = now
        wait_ns = -1 if timeout_sec is None or timeout_sec < 0 else int(timeout_sec * 1e9)
        if not with_services and plan.services:
            until_services = self._services_at + SERVICE_PERIOD - now
            wait_ns = int(until_services * 1e9) if wait_ns < 0 else min(
                wait_ns, int(until_services * 1e9))
        context = self._context.handle
        if context is None:  # the context was shut down: nothing more runs
            raise ShutdownException()
        with context:  # the context outlives the wait set, which is destroyed here
            services = plan.services if with_services else ()
            waitables = plan.waitables if with_services else ()
            extra = plan.waitable_entities if with_services else (0, 0, 0, 0, 0)
            wait_set = WaitSet(len(plan.subscriptions) + extra[0], 2 + extra[1],
                                      len(plan.timers) + extra[2], extra[3],
                                      len(services) + extra[4], 0, context)
            try:
                try:
                    add = wait_set.add_subscription
                    for handle in plan.subscriptions:
                        add(handle)
                    add = wait_set.add_timer
                    for handle in plan.timers:
                        add(handle)
                    add = wait_set.add_service
                    for handle in services:
                        add(handle)
                    for waitable in waitables:
                        waitable.add_to_wait_set(wait_set)
                except (InvalidHandle, RCLError):  # an entity destroyed behind its node's back
                    self._plan = None  # made again, from the nodes as they are, next time
                    return
                wait_set.add_guard_condition(self._guard.handle)
                wait_set.add_guard_condition(self._sigint_gc.handle)
                wait_set.wait(wait_ns)
                if self._is_shutdown:
                    raise ShutdownException()
                if not self._context.ok():
                    raise ExternalShutdownException()
                index = plan.index
                ready_timers = wait_set.get_ready_entities("timer")
                ready = [index[p] for p in ready_timers]
                if plan.wall_timers.timers:
                    ready += plan.wall_timers.due(ready_timers, index)
                ready += [index[p] for p in wait_set.get_ready_entities("subscription")]
                if services:
                    ready += [index[p] for p in wait_set.get_ready_entities("service")
                              if p in index]  # an action server's own: its waitable runs them
                ready += [index[id(w)] for w in waitables if w.is_ready(wait_set)]
            finally:
                wait_set.destroy_when_not_in_use()
        ready.sort(key=_position)
        after = self._after  # the hand-off: what a callback published locally runs next
        for _, run, entity in ready:
            run(entity)
            after()
        plan.wall_timers.align()

    def _run_waitable(self, waitable: Any) -> None:
        """Take what ``waitable`` (an action server) has and run its ``execute``: to its end
        at once when it does not wait; else as rclpy's task, which rclpy's own path resumes."""
        coroutine = waitable.execute(waitable.take_data())
        try:
            coroutine.send(None)
        except StopIteration:
            return
        self.create_task(coroutine)

    _services_at = -SERVICE_PERIOD
    _plan: _Plan | None = None
    _sigint_gc: Any = None  # read by __del__ when a stop cut __init__ short


class _WallTimers:
    """The wall-clock timers of a plan: phase-aligned, and run early within the slack.

    Timers started milliseconds apart (one per node, as the nodes are built) would
    each need a wake-up of their own. When a wake-up finds a timer not aligned yet
    whose period is a multiple of a period due now, it resets that timer and every
    timer it ran, together, after their callbacks: rcl makes each due one period
    later, from the same instant. A timer called early keeps its phase (rcl: its
    next call is its last due time plus its period), so the group stays one
    wake-up per period.

    :param aligned: pointers of the timers already aligned, kept by the executor.
    """

    def __init__(self, timers: list[Any], aligned: set[int]) -> None:
        self.timers = [(timer, timer.handle.pointer, timer.timer_period_ns)
                       for timer in timers]
        self.aligned = aligned
        self._reset: list[Any] = []

    def due(self, ready: list[int], index: dict[int, _Entry]) -> list[_Entry]:
        """The timers to run in this wake-up besides ``ready``: those due within
        :data:`TIMER_SLACK`. Notes what :meth:`align` resets after the callbacks."""
        ready_set = set(ready)
        ready_periods = [period for _, pointer, period in self.timers if pointer in ready_set]
        due: list[_Entry] = []
        ran: list[Any] = []
        joining: list[Any] = []
        for timer, pointer, period in self.timers:
            if pointer in ready_set:
                ran.append(timer)
                continue
            try:
                with timer.handle:
                    if timer.handle.is_timer_canceled():
                        continue
                    if pointer not in self.aligned:
                        if any(period % every == 0 for every in ready_periods):
                            joining.append(timer)
                        continue
                    if timer.handle.time_until_next_call() > _TIMER_SLACK_NS:
                        continue
            except InvalidHandle:
                continue
            ran.append(timer)
            position, _, entity = index[pointer]
            due.append((position, _run_early, entity))
        if joining:
            self._reset = ran + joining
        return due

    def align(self) -> None:
        """Reset the timers :meth:`due` noted, from one instant: they are in phase."""
        for timer in self._reset:
            try:
                with timer.handle:
                    timer.handle.reset_timer()
                    self.aligned.add(timer.handle.pointer)
            except InvalidHandle:
                continue
        self._reset = []


_Entry = tuple[int, Callable[[Any], object], Any]
"""(position in the order callbacks run, how to run it, the entity)."""


class _Plan:
    """What one wait waits on, in the order callbacks run: node by node, its timers,
    then its subscriptions, then its services, each in creation order.

    :ivar index: entity pointer -> (position in that order, how to run it, the entity).
    :ivar wall_timers: the timers not on sim time, aligned and run early (:data:`TIMER_SLACK`).
    :param quiet: subscriptions not to wait on (:attr:`qf_ros.handoff.ProcessHandoff.quiet`).
    :param aligned: the executor's wall timers already in phase (:class:`_WallTimers`).
    """

    def __init__(self, key: tuple[tuple[int, int | None], ...], nodes: list[Any],
                 quiet: frozenset[int], aligned: set[int],
                 run_waitable: Callable[[Any], object] = lambda waitable: None) -> None:
        self.key = key
        self.timers: list[Any] = []
        self.subscriptions: list[Any] = []
        self.services: list[Any] = []
        self.waitables: list[Any] = []  # action servers: waited on with the services
        counts = [0, 0, 0, 0, 0]  # their subscriptions, guards, timers, clients, services
        self.wall_timers = _WallTimers([timer for node in nodes for timer in node.timers
                                        if not _on_sim_time(timer)], aligned)
        self.index: dict[int, tuple[int, Callable[[Any], object], Any]] = {}
        for node in nodes:
            for entities, handles, run in ((node.timers, self.timers, _run_timer),
                                           (node.subscriptions, self.subscriptions,
                                            take_and_run),
                                           (node.services, self.services, _run_service)):
                for entity in entities:
                    try:
                        pointer = entity.handle.pointer
                    except InvalidHandle:  # destroyed, still listed by its node
                        continue
                    if pointer not in quiet:  # quiet: only the hand-off reaches it
                        handles.append(entity.handle)
                    self.index[pointer] = (len(self.index), run, entity)
            for waitable in node.waitables:
                self.waitables.append(waitable)
                n = waitable.get_num_entities()
                counts = [a + b for a, b in zip(counts, (
                    n.num_subscriptions, n.num_guard_conditions, n.num_timers, n.num_clients,
                    n.num_services))]
                self.index[id(waitable)] = (len(self.index), run_waitable, waitable)
        self.waitable_entities = tuple(counts)


def _on_sim_time(timer: Any) -> bool:
    """Whether ``timer`` runs on a ROS clock whose time is overridden by /clock now."""
    try:
        return bool(timer.clock.clock_type == ClockType.ROS_TIME
                    and timer.clock.ros_time_is_active)
    except (AttributeError, InvalidHandle):
        return True  # unknown: never run it early


def _position(item: tuple[int, Callable[[Any], object], Any]) -> int:
    return item[0]


def _nothing() -> None:
    return None


def _lean(node: Any) -> bool:
    """Whether every entity of ``node`` is one the lean path runs: no clients, guard
    conditions or waitables other than action servers."""
    return not (any(True for _ in node.clients) or any(True for _ in node.guards)
                or not all(isinstance(w, ActionServer) for w in node.waitables))


def _plain(result: Any, callback: Any) -> Any:
    """``result`` of ``callback``, refused when it is a coroutine (whose body has not run).

    Checking what came back is an isinstance test; asking ``inspect`` about the
    callback before every call was a measurable share of a container's time.
    """
    if inspect.iscoroutine(result):
        result.close()
        raise TypeError(f"LeanExecutor runs plain callbacks only, not {callback!r}")
    return result


def _fire(timer: Any, when_ready: bool) -> None:
    try:
        with timer.handle:
            if when_ready and not timer.handle.is_timer_ready():  # cancelled since the wait
                return
            timer.handle.call_timer()
    except InvalidHandle:  # destroyed by an earlier callback of this wake-up
        return
    _plain(timer.callback(), timer.callback)


def _run_timer(timer: Any) -> None:
    _fire(timer, when_ready=True)


def _run_early(timer: Any) -> None:
    """Call ``timer`` ahead of its due time (:data:`TIMER_SLACK`); rcl keeps its phase."""
    _fire(timer, when_ready=False)


def take_and_run(sub: Any) -> bool:
    """Take one waiting message of the subscription ``sub`` and run its callback.

    :return: whether there was a message (False also when ``sub`` was destroyed).
    """
    try:
        with sub.handle:
            taken = sub.handle.take_message(sub.msg_type, sub.raw)
    except InvalidHandle:
        return False
    if taken is None:
        return False
    if takes_message_only(sub):
        _plain(sub.callback(taken[0]), sub.callback)
    else:
        _plain(sub.callback(*taken), sub.callback)
    return True


def _run_service(srv: Any) -> None:
    try:
        with srv.handle:
            request, header = srv.handle.service_take_request(srv.srv_type.Request)
    except InvalidHandle:
        return
    if header is None:
        return
    response = _plain(srv.callback(request, srv.srv_type.Response()), srv.callback)
    srv.send_response(response, header)
