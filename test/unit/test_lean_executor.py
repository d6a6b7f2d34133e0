"""qf_ros.executor.LeanExecutor: rclpy's callback order, services, fallback and shutdown.

Real rclpy nodes in a private ``Context`` on a private domain (:data:`DOMAIN_ID`,
outside the range ``run_mission.py`` picks from); waits are on conditions with
timeouts, nothing is timed.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
from spinning import private_context

DOMAIN_ID = 105
"""Private ROS domain of the test (run_mission.py picks 1-100)."""
TIMEOUT = 15.0
"""Longest wait for discovery or delivery [s]."""


@pytest.fixture
def context() -> Iterator[Any]:
    with private_context(DOMAIN_ID) as made:
        yield made


def _until(condition: Callable[[], bool], spin: Callable[[], None]) -> None:
    deadline = time.monotonic() + TIMEOUT
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        spin()


def _callback_order(context: Any, executor_class: type) -> list[str]:
    """Two nodes, each with two timers and a subscription, all ready for one wait."""
    from std_msgs.msg import Int32

    from qf_ros.lean_node import LeanNode

    log: list[str] = []
    executor = executor_class(context=context)
    source = LeanNode("source", context=context)
    nodes = []
    for name in ("a", "b"):
        node = LeanNode(name, context=context)
        node.create_subscription(Int32, f"/order_{name}", lambda m, n=name: log.append(
            f"{n}.sub{m.data}"), 10)
        for k in (1, 2):
            node.create_timer(0.05, lambda n=name, k=k: log.append(f"{n}.timer{k}"),
                              autostart=False)
        nodes.append(node)
        executor.add_node(node)
    publishers = [source.create_publisher(Int32, f"/order_{n}", 10) for n in ("a", "b")]
    _until(lambda: all(p.get_subscription_count() for p in publishers), lambda: time.sleep(0.05))
    for publisher in publishers:
        publisher.publish(Int32(data=7))
    time.sleep(0.3)  # both samples delivered into the readers' queues
    for node in nodes:
        for timer in node.timers:
            timer.reset()
    time.sleep(0.2)  # every timer over its period
    _until(lambda: len(log) >= 6, lambda: executor.spin_once(timeout_sec=0.0))
    for node in [*nodes, source]:
        node.destroy_node()
    executor.shutdown()
    return log[:6]


def test_runs_ready_callbacks_in_rclpy_order(context: Any) -> None:
    from rclpy.executors import SingleThreadedExecutor

    from qf_ros.executor import LeanExecutor

    # node by node (in the executor's node order, a set in rclpy), in each node its
    # timers in creation order, then its subscriptions
    by_node = {"a": ["a.timer1", "a.timer2", "a.sub7"], "b": ["b.timer1", "b.timer2", "b.sub7"]}
    allowed = [by_node["a"] + by_node["b"], by_node["b"] + by_node["a"]]
    assert _callback_order(context, SingleThreadedExecutor) in allowed
    assert _callback_order(context, LeanExecutor) in allowed


def test_serves_parameters_and_hands_clients_to_rclpy(context: Any) -> None:
    """A node's parameter services answer, and a node with a client still gets its reply."""
    from rcl_interfaces.srv import GetParameters
    from rclpy.node import Node

    from qf_ros.executor import LeanExecutor

    server = Node("server", context=context)
    server.declare_parameter("formation_offset_x", 2.5)
    client_node = Node("asker", context=context)
    client = client_node.create_client(GetParameters, "/server/get_parameters")
    executor = LeanExecutor(context=context)
    executor.add_node(server)
    executor.add_node(client_node)
    try:
        _until(client.service_is_ready, lambda: executor.spin_once(timeout_sec=0.05))
        future = client.call_async(GetParameters.Request(names=["formation_offset_x"]))
        executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
        assert future.done()
        assert future.result().values[0].double_value == pytest.approx(2.5, abs=0.0)
    finally:
        server.destroy_node()
        client_node.destroy_node()
        executor.shutdown()


def test_an_action_server_is_served_on_the_lean_path(context: Any) -> None:
    """A node with an action server stays on the lean path (no fallback to rclpy's
    spin_once) and its goals, feedback, results and cancels go through."""
    from rclpy.action import ActionClient, ActionServer, CancelResponse
    from rclpy.executors import SingleThreadedExecutor

    from qf_interfaces.action import Land
    from qf_ros.executor import LeanExecutor
    from qf_ros.lean_node import LeanNode

    server_node = LeanNode("station", context=context)
    handles: list[Any] = []

    def execute(handle: Any) -> Any:
        handle.publish_feedback(Land.Feedback(distance_left=3.0))
        if handle.is_cancel_requested:
            handle.canceled()
            return Land.Result(message="cancelled")
        handle.succeed()
        return Land.Result(success=True, message="landed")

    def accepted(handle: Any) -> None:
        handles.append(handle)
        if len(handles) == 1:
            handle.execute()  # the second waits for its cancel

    ActionServer(server_node, Land, "/formation1/ground_station/land", execute,
                 handle_accepted_callback=accepted,
                 cancel_callback=lambda handle: CancelResponse.ACCEPT)
    lean = LeanExecutor(context=context)
    lean.add_node(server_node)
    fallbacks: list[int] = []
    original = SingleThreadedExecutor.spin_once

    def counted(self: Any, timeout_sec: float | None = None) -> None:
        if self is lean:  # not the client's executor
            fallbacks.append(1)
        original(self, timeout_sec)

    client_node = LeanNode("operator", context=context)
    client = ActionClient(client_node, Land, "/formation1/ground_station/land")
    other = SingleThreadedExecutor(context=context)
    other.add_node(client_node)
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [other.spin_once(timeout_sec=0.02)
                                               for _ in iter(stop.is_set, True)])
    spinner.start()
    try:
        _until(client.server_is_ready, lambda: lean.spin_once(timeout_sec=0.05))
        assert lean._plan_for(lean.get_nodes()) is not None  # the lean path takes it
        feedback: list[float] = []
        sent = client.send_goal_async(Land.Goal(), feedback_callback=lambda m: feedback.append(
            m.feedback.distance_left))
        SingleThreadedExecutor.spin_once = counted  # type: ignore[method-assign]
        _until(sent.done, lambda: lean.spin_once(timeout_sec=0.05))
        result = sent.result().get_result_async()
        _until(result.done, lambda: lean.spin_once(timeout_sec=0.05))
        assert result.result().result.message == "landed" and feedback == [3.0]
        second = client.send_goal_async(Land.Goal())
        _until(lambda: second.done() and len(handles) == 2,
               lambda: lean.spin_once(timeout_sec=0.05))
        cancel = second.result().cancel_goal_async()
        _until(cancel.done, lambda: lean.spin_once(timeout_sec=0.05))
        assert len(cancel.result().goals_canceling) == 1
        handles[1].execute()  # its coroutine ends it as cancelled
        _until(lambda: not handles[1].is_active, lambda: lean.spin_once(timeout_sec=0.05))
        for _ in range(3):  # rclpy's tasks (result futures' callbacks) run, then are gone
            lean.spin_once(timeout_sec=0.05)
        before = len(fallbacks)
        for _ in range(5):
            lean.spin_once(timeout_sec=0.02)
        assert len(fallbacks) == before  # no task left: every wake-up on the lean path
    finally:
        SingleThreadedExecutor.spin_once = original  # type: ignore[method-assign]
        stop.set()
        spinner.join()
        other.shutdown()
        lean.shutdown()


def test_spin_ends_when_the_context_shuts_down(context: Any) -> None:
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from qf_ros.executor import LeanExecutor
    from qf_ros.lean_node import LeanNode

    node = LeanNode("spinner", context=context)
    ticks: list[int] = []
    node.create_timer(0.01, lambda: ticks.append(1))
    executor = LeanExecutor(context=context)
    executor.add_node(node)
    ended: list[str] = []

    def spin() -> None:
        try:
            executor.spin()
        except ExternalShutdownException:  # as rclpy's executors end on it
            ended.append("external shutdown")

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    _until(lambda: len(ticks) >= 3, lambda: time.sleep(0.01))
    rclpy.try_shutdown(context=context)
    spinner.join(TIMEOUT)
    assert not spinner.is_alive(), "spin() went on after the context shut down"
    assert ended == ["external shutdown"]
    executor.shutdown()
    node.destroy_node()


def test_a_coroutine_callback_is_refused_before_its_body_runs(context: Any) -> None:
    from qf_ros.executor import LeanExecutor
    from qf_ros.lean_node import LeanNode

    node = LeanNode("async_timer", context=context)
    ran: list[int] = []

    async def tick() -> None:
        ran.append(1)

    node.create_timer(0.01, tick)
    executor = LeanExecutor(context=context)
    executor.add_node(node)
    try:
        with pytest.raises(TypeError, match="plain callbacks only"):
            _until(lambda: False, lambda: executor.spin_once(timeout_sec=0.05))
        assert ran == []
    finally:
        node.destroy_node()
        executor.shutdown()


def test_wall_timers_started_apart_share_one_wake_up_per_period(context: Any) -> None:
    """Six nodes' 100 Hz timers and two 10 Hz ones, started milliseconds apart: once
    aligned they run in one wake-up per period, and each still runs at its own rate."""
    from qf_ros.executor import LeanExecutor
    from qf_ros.lean_node import LeanNode

    executor = LeanExecutor(context=context)
    calls: dict[str, int] = {}
    wakes = [0]
    for k in range(6):
        node = LeanNode(f"timed{k}", context=context)
        for period in (0.01, 0.1) if k < 2 else (0.01,):
            name = f"{k}@{period}"
            calls[name] = 0
            node.create_timer(period, lambda n=name: calls.__setitem__(n, calls[n] + 1))
        executor.add_node(node)
        time.sleep(0.0017)  # apart by more than the slack (1 ms)
    run = executor._wait_and_run

    def counted(*args: Any, **kwargs: Any) -> None:
        wakes[0] += 1
        run(*args, **kwargs)

    executor._wait_and_run = counted  # type: ignore[method-assign]
    settle = time.monotonic() + 0.3
    while time.monotonic() < settle:
        executor.spin_once(0.1)
    before, wakes[0] = dict(calls), 0
    start = time.monotonic()
    while time.monotonic() - start < 1.0:
        executor.spin_once(0.1)
    elapsed = time.monotonic() - start
    ran = {name: calls[name] - before[name] for name in calls}
    for name, count in ran.items():
        rate = 1.0 / float(name.split("@")[1])
        # late wakes skip periods (rcl), early ones never double one
        assert count <= rate * elapsed + 1.5, (name, count)
        assert count >= 0.5 * rate * elapsed, (name, count)
    assert wakes[0] <= 1.5 * 100 * elapsed, (wakes[0], ran)  # not one per timer (~600)
    for node in executor.get_nodes():
        node.destroy_node()


def test_sim_time_timers_never_run_early(context: Any) -> None:
    """A timer on sim time is run only when its time has come on /clock."""
    from rclpy.clock import ROSClock
    from rclpy.parameter import Parameter
    from rclpy.time import Time

    from qf_ros.executor import LeanExecutor
    from qf_ros.lean_node import LeanNode

    executor = LeanExecutor(context=context)
    node = LeanNode("sim_timed", context=context,
                    parameter_overrides=[Parameter("use_sim_time", value=True)])
    clock = node.get_clock()
    assert isinstance(clock, ROSClock)
    assert clock.ros_time_is_active
    clock.set_ros_time_override(Time(nanoseconds=1))
    ran: list[int] = []
    node.create_timer(0.01, lambda: ran.append(clock.now().nanoseconds))
    executor.add_node(node)
    for sim_ns in (9_500_001, 10_000_001, 19_500_001, 20_000_001):  # 0.5 ms before, due
        clock.set_ros_time_override(Time(nanoseconds=sim_ns))
        executor.spin_once(0.05)
    assert ran == [10_000_001, 20_000_001]
    node.destroy_node()
