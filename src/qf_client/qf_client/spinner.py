"""One rclpy node for a script, spun in a thread of its own, and waits on the run's clock.

The script's thread never touches an rclpy entity: clients, subscriptions and their
calls are made in the spinning thread (:meth:`Spinner.call`), whose callbacks only
store what came and set events. rclpy's ``ActionClient.send_goal_async`` from another
thread than the executor's can lose the server's answer (it registers the request
after sending it), so this is not only tidiness.

The node lives in a private rclpy ``Context`` (its own DDS participant), initialised
without rclpy's signal handlers: the client needs no ``rclpy.init()`` of the script and
leaves one the script made alone, and a Ctrl-C stays a ``KeyboardInterrupt``.
"""

from __future__ import annotations

import concurrent.futures
import threading
import time
from collections.abc import Callable
from typing import Any, TypeVar, cast

import rclpy
from rclpy.action import ActionClient
from rclpy.client import Client
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from .errors import ClientError, NotFound

T = TypeVar("T")

POLL_PERIOD = 0.01
"""[s; wall] between two looks at a condition a script waits on (a lockstep step is 10 ms
of sim time)."""
SPIN_PERIOD = 0.1
"""[s; wall] longest wait of the spinning thread, so that :meth:`Spinner.close` stops it."""
SERVER_POLL = 0.1
"""[s; wall] between two looks at the graph for a server or a topic (each a call into the
spinning thread)."""
CALL_TIMEOUT = 10.0
"""[s; wall] for the spinning thread to run a call (it only waits for callbacks)."""


class Spinner:
    """A node in a private context, spun by a single-threaded executor in a thread.

    :param name: the node's name.
    :param domain_id: the ROS domain; None: ``ROS_DOMAIN_ID`` (else 0), as rclpy reads it.
    """

    def __init__(self, name: str, domain_id: int | None = None) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        try:
            self.node = rclpy.create_node(name, context=self.context,
                                          start_parameter_services=False)
            self.executor = SingleThreadedExecutor(context=self.context)
            self.executor.add_node(self.node)
        except BaseException:
            rclpy.try_shutdown(context=self.context)
            raise
        self._clients: dict[str, Client | ActionClient] = {}
        self._stop = threading.Event()
        self._failure: BaseException | None = None
        self._thread = threading.Thread(target=self._spin, name=f"{name}-spin", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while not self._stop.is_set() and self.context.ok():
                self.executor.spin_once(timeout_sec=SPIN_PERIOD)
        except ExternalShutdownException:
            pass
        except BaseException as error:  # said by every wait of the script's thread
            self._failure = error

    def _check_alive(self) -> None:
        if self._failure is not None:
            raise ClientError(f"the client's ROS thread failed: "
                              f"{type(self._failure).__name__}: {self._failure}")
        if self._stop.is_set() or not self.context.ok():
            raise ClientError("the client is closed (Fleet.close, or rclpy shut down)")

    def call(self, fn: Callable[[], T]) -> T:
        """``fn()`` run in the spinning thread; what it returns, or raises.

        :raises ClientError: the client is closed, or its thread did not run ``fn`` within
            :data:`CALL_TIMEOUT`.
        """
        if threading.current_thread() is self._thread:
            return fn()
        self._check_alive()
        done: concurrent.futures.Future[T] = concurrent.futures.Future()

        def run() -> None:
            try:
                done.set_result(fn())
            except BaseException as error:  # handed to the waiting thread
                done.set_exception(error)

        self.executor.create_task(run)
        try:
            return done.result(CALL_TIMEOUT)
        except concurrent.futures.TimeoutError:
            self._check_alive()
            raise ClientError(f"the client's ROS thread did not run a call within "
                              f"{CALL_TIMEOUT:g} s") from None

    # -- clients ------------------------------------------------------------------
    def service_client(self, kind: Any, name: str) -> Client:
        """The client of service ``name`` (made once, in the spinning thread)."""
        if name not in self._clients:
            self._clients[name] = self.call(lambda: self.node.create_client(kind, name))
        return cast(Client, self._clients[name])

    def action_client(self, kind: Any, name: str) -> ActionClient:
        """The client of action ``name`` (made once, in the spinning thread)."""
        if name not in self._clients:
            self._clients[name] = self.call(lambda: ActionClient(self.node, kind, name))
        return cast(ActionClient, self._clients[name])

    def wait_for_server(self, ready: Callable[[], bool], name: str, timeout: float) -> None:
        """Wait until ``ready()`` (a client's ``service_is_ready``/``server_is_ready``).

        :raises NotFound: not within ``timeout`` [s; wall], naming ``name`` and the domain.
        """
        if not self.wait_wall(lambda: self.call(ready), timeout, SERVER_POLL):
            raise NotFound(f"no server of {name} on ROS_DOMAIN_ID={self.domain_id} after "
                           f"{timeout:g} s (is the run up? a station taking over?)")

    @property
    def domain_id(self) -> int:
        return int(self.context.get_domain_id())

    # -- the clock ----------------------------------------------------------------
    def now(self) -> float:
        """The node's clock [s]: sim time from ``/clock`` once :meth:`use_sim_time`, else
        the system's (0 in sim time until the first ``/clock`` message)."""
        return float(self.node.get_clock().now().nanoseconds) * 1e-9

    def use_sim_time(self) -> None:
        """Take the node's time from ``/clock`` from now on."""
        self.call(lambda: self.node.set_parameters(
            [Parameter("use_sim_time", Parameter.Type.BOOL, True)]))

    def wait_run(self, done: Callable[[], bool], timeout: float | None) -> bool:
        """Wait until ``done()``; False when ``timeout`` [s; the node's clock] passed first.

        :param timeout: None: no limit.
        :raises ClientError: the client closed or its thread failed meanwhile.
        """
        return self._wait(done, timeout, self.now, POLL_PERIOD)

    def wait_wall(self, done: Callable[[], bool], timeout: float,
                  period: float = POLL_PERIOD) -> bool:
        """As :meth:`wait_run` on the wall clock (discovery, answers of servers), looking
        every ``period`` [s]."""
        return self._wait(done, timeout, time.monotonic, period)

    def _wait(self, done: Callable[[], bool], timeout: float | None,
              clock: Callable[[], float], period: float) -> bool:
        deadline = None if timeout is None else clock() + timeout
        while not done():
            self._check_alive()
            if deadline is not None and clock() >= deadline:
                return done()
            time.sleep(period)
        return True

    def close(self) -> None:
        """Stop the thread, destroy the node, shut the context down; idempotent."""
        if self._stop.is_set():
            return
        self._stop.set()
        self.executor.wake()
        self._thread.join(timeout=CALL_TIMEOUT)
        self.executor.shutdown(timeout_sec=0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
