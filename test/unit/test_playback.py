"""Bag replay: the timing (qf_bag.playback, pure) and one replay into a real graph.

The graph test runs in a private rclpy ``Context`` on a private domain
(:data:`DOMAIN_ID`), plays a 0.2 s bag of two reliable topics plus ``/clock`` into
a subscriber node of the same context, and waits on conditions with timeouts
(discovery, then every message), never on fixed sleeps.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from rosbags.interfaces import QosDurability, QosReliability
from synthetic_runs import BAG_START_NS, SyntheticBag, offered_qos, tool

from qf_bag.playback import (
    DEFAULT_DEPTH,
    NS,
    ClockTick,
    PlaybackError,
    PlaybackTiming,
    choose_qos,
    playback_events,
    select_topics,
    wait_time,
)

DOMAIN_ID = 64
"""Private ROS domain of the graph test."""
TIMEOUT = 15.0
"""Longest wait for discovery or delivery [s]."""
T0 = 1_000 * NS


def _messages(times_s: list[float]) -> Callable[[], list[tuple[int, str]]]:
    return lambda: [(T0 + int(round(t * NS)), f"m{k}") for k, t in enumerate(times_s)]


# --------------------------------------------------------------------------
# Timing (pure)
# --------------------------------------------------------------------------

def test_messages_are_due_at_their_recorded_time_over_the_rate() -> None:
    timing = PlaybackTiming(T0, T0 + 3 * NS, rate=2.0, start_offset=1.0)
    events = list(playback_events(_messages([0.0, 1.0, 2.0, 3.0]), timing))
    assert [(e.due, e.item) for e in events] == [(0.0, "m1"), (0.5, "m2"), (1.0, "m3")]
    assert timing.span == 2.0 and timing.loop_period == 1.0


def test_loops_repeat_the_bag_one_period_later() -> None:
    timing = PlaybackTiming(T0, T0 + 2 * NS, rate=1.0, loop=True)
    events = list(playback_events(_messages([0.0, 0.5, 2.0]), timing, loops=2))
    assert [(e.due, e.item, e.loop_index) for e in events] == [
        (0.0, "m0", 0), (0.5, "m1", 0), (2.0, "m2", 0), (2.0, "m0", 1), (2.5, "m1", 1),
        (4.0, "m2", 1)]
    assert timing.bag_time_ns(2.5) == T0 + NS // 2  # the clock jumps back at each loop


def test_clock_ticks_come_first_and_show_the_played_time() -> None:
    timing = PlaybackTiming(T0, T0 + 1 * NS, rate=2.0)
    # a tick every 0.25 s of wall time
    events = list(playback_events(_messages([0.0, 1.0]), timing, clock_rate=4.0))
    shown = [(e.due, e.item.bag_time_ns - T0 if isinstance(e.item, ClockTick) else e.item)
             for e in events]
    assert shown == [(0.0, 0), (0.0, "m0"), (0.25, NS // 2), (0.5, NS), (0.5, "m1")]


def test_clock_holds_at_the_end_without_loop() -> None:
    timing = PlaybackTiming(T0, T0 + 4 * NS, rate=1.0, start_offset=1.0)
    assert timing.bag_time_ns(-1.0) == T0 + NS
    assert timing.bag_time_ns(1.5) == T0 + 5 * NS // 2
    assert timing.bag_time_ns(100.0) == T0 + 4 * NS


@pytest.mark.parametrize(("rate", "offset", "match"), [
    (0.0, 0.0, "rate"), (float("nan"), 0.0, "rate"), (1.0, -1.0, "start offset"),
    (1.0, 5.0, "start offset")])
def test_bad_rate_or_offset_is_refused(rate: float, offset: float, match: str) -> None:
    with pytest.raises(PlaybackError, match=match):
        PlaybackTiming(T0, T0 + 4 * NS, rate=rate, start_offset=offset)


def test_wait_time_is_never_negative() -> None:
    assert wait_time(2.0, 0.5) == 1.5
    assert wait_time(2.0, 3.0) == 0.0


def test_qos_serves_every_recorded_subscriber() -> None:
    reliable, best_effort = offered_qos(True), offered_qos(False)
    assert choose_qos([best_effort, reliable]).reliable
    assert not choose_qos([best_effort]).reliable
    assert choose_qos([offered_qos(True, transient_local=True)]).transient_local
    assert choose_qos([]).reliable and choose_qos([]).depth == DEFAULT_DEPTH
    # rmw reports 0 for "unknown"
    assert choose_qos([offered_qos(False, depth=0)]).depth == DEFAULT_DEPTH
    assert choose_qos([offered_qos(True, depth=50)]).depth == 50
    # rmw's values
    assert QosReliability.RELIABLE.value == 1 and QosDurability.TRANSIENT_LOCAL.value == 1


def test_unknown_topics_are_refused_with_the_bag_topics_listed() -> None:
    available = {"/a": "x/msg/A", "/b": "x/msg/B"}
    assert select_topics(available, None) == ["/a", "/b"]
    assert select_topics(available, ["/b"]) == ["/b"]
    with pytest.raises(PlaybackError, match=r"not in the bag: /c; the bag has: /a, /b"):
        select_topics(available, ["/c"])


# --------------------------------------------------------------------------
# Into a real graph
# --------------------------------------------------------------------------

COUNT = 20
CONTROL = "/formation1/quad1/control"
STATUS = "/formation1/quad1/status"


def _small_bag(path: Path) -> Path:
    b = SyntheticBag()
    for k in range(COUNT):
        b.control(1, 1, 0.01 * k, (float(k), 0.0, 0.0, 0.0))
        b.status(1, 1, 0.01 * k + 0.005, scheme="servo", source="ground_station", mode="tracking",
                 station="formation1/ground_station", phase="track", command_age=float(k),
                 commanded=(0, 0, 10), position=(0, 0, 10))
    return b.write(path)


def _spin_until(executor: Any, condition: Callable[[], bool], what: str) -> None:
    deadline = time.monotonic() + TIMEOUT
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {TIMEOUT:g} s waiting for {what}")
        executor.spin_once(timeout_sec=0.05)


def test_play_bag_republishes_every_message_in_order(tmp_path: Path) -> None:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from qf_interfaces.msg import AgentStatus, ControlInput

    BagPlayer = tool("play_bag").BagPlayer
    bag = _small_bag(tmp_path / "bag")
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    executor = SingleThreadedExecutor(context=context)
    listener = rclpy.create_node("listener", context=context)
    publisher_node = rclpy.create_node("bag_player", context=context)
    player = None
    received: dict[str, list[float]] = {CONTROL: [], STATUS: []}
    order: list[str] = []
    clocks: list[int] = []
    try:
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        best_effort = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
        subs = [
            listener.create_subscription(
                ControlInput, CONTROL,
                lambda m: (received[CONTROL].append(m.thrust), order.append(CONTROL)), reliable),
            listener.create_subscription(
                AgentStatus, STATUS,
                lambda m: (received[STATUS].append(m.command_age), order.append(STATUS)),
                reliable),
            listener.create_subscription(
                Clock, "/clock", lambda m: clocks.append(m.clock.sec * NS + m.clock.nanosec),
                best_effort),
        ]
        executor.add_node(listener)
        player = BagPlayer(publisher_node, bag, rate=1.0, clock=True)
        assert sorted(player.publishers) == [CONTROL, STATUS]
        _spin_until(executor, lambda: all(p.get_subscription_count() > 0
                                          for p in player.publishers.values())
                    and player.clock.get_subscription_count() > 0
                    and all(s.get_publisher_count() > 0 for s in subs), "discovery")
        result: dict[str, Any] = {}
        thread = threading.Thread(target=lambda: result.setdefault("stats", player.play()))
        thread.start()
        _spin_until(executor, lambda: len(received[CONTROL]) == COUNT
                    and len(received[STATUS]) == COUNT and not thread.is_alive(), "every message")
        thread.join(TIMEOUT)
        for _ in range(5):  # take whatever clock ticks are still queued
            executor.spin_once(timeout_sec=0.01)
    finally:
        if player is not None:
            player.close()
        executor.shutdown()
        listener.destroy_node()
        publisher_node.destroy_node()
        rclpy.try_shutdown(context=context)

    assert received[CONTROL] == [float(k) for k in range(COUNT)]
    assert received[STATUS] == [float(k) for k in range(COUNT)]
    assert result["stats"].published == {CONTROL: COUNT, STATUS: COUNT}
    assert sorted(set(order)) == [CONTROL, STATUS]
    assert clocks, "no /clock received"
    assert clocks == sorted(clocks)
    assert all(BAG_START_NS <= c <= BAG_START_NS + COUNT * 10_000_000 for c in clocks)


def test_play_bag_cli_refuses_bad_input(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    play_bag = tool("play_bag")
    monkeypatch.setenv("ROS_DOMAIN_ID", str(DOMAIN_ID))
    assert play_bag.main([str(tmp_path / "missing")]) == 2
    assert "not a bag folder" in capsys.readouterr().err
    bag = _small_bag(tmp_path / "bag")
    assert play_bag.main([str(bag), "--start-offset", "5", "--delay", "0"]) == 2
    assert "start offset" in capsys.readouterr().err
    assert play_bag.main([str(bag), "--topics", "/nope", "--delay", "0"]) == 2
    assert "not in the bag: /nope" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        play_bag.main([str(bag), "--rate", "0"])
