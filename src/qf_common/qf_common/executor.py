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
on that order (:mod:`qf_common.lockstep`), so trajectories are the same as
with rclpy's executor. Its wait set is built with a few C calls per entity and
destroyed before the callbacks run, while the context is held: a wait set
kept across calls outlived the context at exit and crashed the interpreter.
What it does not do itself (clients, waitables, guard conditions of a node,
tasks, coroutine callbacks) it hands to rclpy's own ``spin_once``, so
nothing is lost, only not sped up.
"""

from __future__ import annotations

import contextlib
import inspect
from collections.abc import Callable
from typing import Any

from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, ShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from .handoff import ProcessHandoff

__all__ = ["LeanExecutor", "take_and_run"]


class LeanExecutor(SingleThreadedExecutor):
    """rclpy's SingleThreadedExecutor, with the wait set built in a few C calls.

    ``spin``, ``spin_once``, ``add_node`` and ``shutdown`` behave as in rclpy.

    :param handoff: the process's local hand-off (:mod:`qf_common.handoff`): what a
        callback published to the process's own subscriptions runs right after it.
    """

    def __init__(self, *args: Any, handoff: ProcessHandoff | None = None,
                 **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.handoff = handoff
        self._after: Callable[[], object] = (handoff.drain if handoff is not None
                                            else _nothing)

    def spin_once(self, timeout_sec: float | None = None) -> None:
        nodes = self.get_nodes()
        if self.handoff is not None:
            self.handoff.drain()  # what was published outside a callback
            self.handoff.recount()
        pending = any(not task.done() for task, _, _ in self._tasks)  # rclpy drops done ones late
        if pending or not all(_lean(node) for node in nodes):
            super().spin_once(timeout_sec)  # what only rclpy's machinery can run
            self._after()
            return
        with contextlib.suppress(ShutdownException):  # shut down while waiting: as rclpy
            self._wait_and_run(nodes, timeout_sec)

    def _wait_and_run(self, nodes: list[Any], timeout_sec: float | None) -> None:
        timers = [list(node.timers) for node in nodes]
        subscriptions = [list(node.subscriptions) for node in nodes]
        services = [list(node.services) for node in nodes]
        size = (sum(map(len, subscriptions)), sum(map(len, timers)), sum(map(len, services)))
        context = self._context.handle
        if context is None:  # the context was shut down: nothing more runs
            raise ShutdownException()
        with context:  # the context outlives the wait set, which is destroyed here
            wait_set = _rclpy.WaitSet(size[0], 2, size[1], 0, size[2], 0, context)
            try:
                for group in subscriptions:
                    for sub in group:
                        wait_set.add_subscription(sub.handle)
                for group in timers:
                    for timer in group:
                        wait_set.add_timer(timer.handle)
                for group in services:
                    for srv in group:
                        wait_set.add_service(srv.handle)
                wait_set.add_guard_condition(self._guard.handle)
                wait_set.add_guard_condition(self._sigint_gc.handle)
                wait_set.wait(-1 if timeout_sec is None or timeout_sec < 0
                              else int(timeout_sec * 1e9))
                if self._is_shutdown:
                    raise ShutdownException()
                if not self._context.ok():
                    raise ExternalShutdownException()
                timers_ready = set(wait_set.get_ready_entities("timer"))
                subs_ready = set(wait_set.get_ready_entities("subscription"))
                services_ready = set(wait_set.get_ready_entities("service"))
            finally:
                wait_set.destroy_when_not_in_use()
        after = self._after  # the hand-off: what a callback published locally runs next
        for node_timers, node_subs, node_services in zip(timers, subscriptions, services):
            for timer in node_timers:
                if timer.handle.pointer in timers_ready:
                    _run_timer(timer)
                    after()
            for sub in node_subs:
                if sub.handle.pointer in subs_ready:
                    take_and_run(sub)
                    after()
            for srv in node_services:
                if srv.handle.pointer in services_ready:
                    _run_service(srv)
                    after()


def _nothing() -> None:
    return None


def _lean(node: Any) -> bool:
    """Whether every entity of ``node`` is one the lean path runs (no clients, waitables...)."""
    return not (any(True for _ in node.clients) or any(True for _ in node.waitables)
                or any(True for _ in node.guards))


def _plain(result: Any, callback: Any) -> Any:
    """``result`` of ``callback``, refused when it is a coroutine (whose body has not run).

    Checking what came back is an isinstance test; asking ``inspect`` about the
    callback before every call was a measurable share of a container's time.
    """
    if inspect.iscoroutine(result):
        result.close()
        raise TypeError(f"LeanExecutor runs plain callbacks only, not {callback!r}")
    return result


def _run_timer(timer: Any) -> None:
    try:
        with timer.handle:
            if not timer.handle.is_timer_ready():  # a timer cancelled since the wait
                return
            timer.handle.call_timer()
    except InvalidHandle:  # destroyed by an earlier callback of this wake-up
        return
    _plain(timer.callback(), timer.callback)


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
    if sub._callback_type is sub.CallbackType.MessageOnly:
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
