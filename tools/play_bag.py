#!/usr/bin/env python3
"""Replay a recorded qf run on its topics, with the recorded timing.

    python tools/play_bag.py bags/RUN [--rate R] [--loop] [--topics T ...] [--clock]
                             [--start-offset S] [--delay S]

Messages are republished as recorded (serialized CDR bytes, no re-encoding), each
at its receive time in the bag scaled by ``--rate``, on a publisher whose QoS
follows what the recorded publishers offered (``qf_bag.playback.choose_qos``).
With ``--clock``, ``rosgraph_msgs/Clock`` is published on ``/clock`` so nodes with
``use_sim_time`` follow the recorded time. A recorded message that cannot be
decoded (``qf_bag.columns``: any process may publish any bytes on a topic) is not
published but counted per topic, and the count printed at the end. The timing is
in ``qf_bag.playback`` (pure, unit-tested); this script only opens the bag and
publishes. The domain is
``ROS_DOMAIN_ID`` as usual. Exit codes: 0 done (or Ctrl-C), 2 bad input.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock

from qf_bag.columns import SkippedMessages
from qf_bag.conversions import message_class
from qf_bag.errors import BagTypeError
from qf_bag.playback import (
    CLOCK_RATE,
    NS,
    ClockTick,
    PlaybackError,
    PlaybackTiming,
    choose_qos,
    playback_events,
    select_topics,
    wait_time,
)
from qf_bag.reader import well_formed

CLOCK_TOPIC = "/clock"
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.BEST_EFFORT)
"""Like rclcpp's ClockQoS; rclpy's time source subscribes best effort, depth 1."""
DEFAULT_DELAY = 0.5
"""Wall time between creating the publishers and the first message [s], for discovery."""


@dataclass
class PlaybackStats:
    """What a replay did.

    :ivar published: messages sent per topic.
    :ivar clock_ticks: ``/clock`` messages sent.
    :ivar max_lag: largest delay of a send behind its due time [s] (the machine was busy).
    :ivar skipped: topics not played, with the reason.
    :ivar undecodable: messages not published because they cannot be decoded (first loop).
    """

    published: dict[str, int] = field(default_factory=dict)
    clock_ticks: int = 0
    max_lag: float = 0.0
    skipped: dict[str, str] = field(default_factory=dict)
    undecodable: SkippedMessages = field(default_factory=SkippedMessages)

    @property
    def total(self) -> int:
        return sum(self.published.values())


def _profile(offered: Sequence[Any]) -> QoSProfile:
    choice = choose_qos(offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=choice.depth,
        reliability=(ReliabilityPolicy.RELIABLE if choice.reliable
                     else ReliabilityPolicy.BEST_EFFORT),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if choice.transient_local
                    else DurabilityPolicy.VOLATILE))


class BagPlayer:
    """Publishers for a bag's topics on ``node``, and the replay loop.

    :param node: the node that publishes (its context decides the domain).
    :param bag: bag folder.
    :param topics: topics to play (``None``: all).
    :param rate: playback speed, > 0.
    :param start_offset: bag time skipped at the start [s].
    :param loop: replay until stopped.
    :param clock: publish ``/clock`` at :data:`qf_bag.playback.CLOCK_RATE`.
    :raises PlaybackError: bad options or topics not in the bag.
    :raises OSError, rosbags errors: the bag cannot be opened.
    """

    def __init__(self, node: Node, bag: Path, *, topics: Sequence[str] | None = None,
                 rate: float = 1.0, start_offset: float = 0.0, loop: bool = False,
                 clock: bool = False) -> None:
        self.node = node
        self.reader = AnyReader([bag])
        self.reader.open()
        try:
            available = {c.topic: c.msgtype for c in self.reader.connections}
            wanted = set(select_topics(available, topics))
            self.timing = PlaybackTiming(self.reader.start_time, self._last_ns(), rate,
                                         start_offset, loop)
            self.stats = PlaybackStats()
            self.publishers: dict[str, Publisher] = {}
            offered: dict[str, list[Any]] = {}
            for c in self.reader.connections:
                if c.topic in wanted:
                    recorded = getattr(c.ext, "offered_qos_profiles", []) or []
                    offered.setdefault(c.topic, []).extend(recorded)
            self.connections = []
            for c in self.reader.connections:
                if c.topic not in wanted:
                    continue
                if c.topic not in self.publishers and c.topic not in self.stats.skipped:
                    try:
                        cls = message_class(c.msgtype)
                    except BagTypeError as error:
                        self.stats.skipped[c.topic] = str(error)
                        node.get_logger().warning(f"not playing {c.topic}: {error}")
                        continue
                    self.publishers[c.topic] = node.create_publisher(
                        cls, c.topic, _profile(offered[c.topic]))
                    self.stats.published[c.topic] = 0
                if c.topic in self.publishers:
                    self.connections.append(c)
            self.clock = node.create_publisher(Clock, CLOCK_TOPIC, CLOCK_QOS) if clock else None
            self.reads = 0  # passes over the bag (one per loop)
        except BaseException:
            self.reader.close()
            raise

    def _last_ns(self) -> int:
        # rosbags' end_time is one past the last message
        return max(int(self.reader.end_time) - 1, int(self.reader.start_time))

    def _messages(self) -> Iterator[tuple[int, tuple[str, bytes]]]:
        counted = self.stats.undecodable if not self.reads else None  # counted in loop 1 only
        self.reads += 1
        recorded = ((c.topic, c.msgtype, t_ns, bytes(raw))
                    for c, t_ns, raw in self.reader.messages(connections=self.connections))
        for topic, _, t_ns, raw in well_formed(self.reader.typestore, recorded, counted):
            yield t_ns, (topic, raw)

    def play(self, stop: threading.Event | None = None, loops: int | None = None) -> PlaybackStats:
        """Replay until the end (or ``loops`` loops, or forever with ``loop``) or ``stop``."""
        stop = stop or threading.Event()
        events = playback_events(self._messages, self.timing,
                                 clock_rate=CLOCK_RATE if self.clock else None, loops=loops)
        started = time.monotonic()
        for event in events:
            pause = wait_time(event.due, time.monotonic() - started)
            if pause > 0 and stop.wait(pause):
                break
            if stop.is_set():
                break
            self.stats.max_lag = max(self.stats.max_lag, time.monotonic() - started - event.due)
            item = event.item
            if isinstance(item, ClockTick):
                if self.clock is not None:
                    msg = Clock()
                    msg.clock.sec, msg.clock.nanosec = divmod(item.bag_time_ns, NS)
                    self.clock.publish(msg)
                    self.stats.clock_ticks += 1
                continue
            topic, raw = item
            self.publishers[topic].publish(raw)  # serialized data: rclpy publishes it as is
            self.stats.published[topic] += 1
        return self.stats

    def close(self) -> None:
        """Close the bag (the publishers go with the node)."""
        self.reader.close()


def nonnegative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"expected a number, found {text!r}") from error
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, found {text!r}")
    return value


def positive_float(text: str) -> float:
    value = nonnegative_float(text)
    if value == 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, found {text!r}")
    return value


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("bag", type=Path, help="bag folder of a run")
    parser.add_argument("--rate", type=positive_float, default=1.0,
                        help="playback speed (default 1; 2 = twice as fast)")
    parser.add_argument("--loop", action="store_true", help="replay until Ctrl-C")
    parser.add_argument("--topics", nargs="+", metavar="T", help="play only these topics")
    parser.add_argument("--clock", action="store_true",
                        help="publish rosgraph_msgs/Clock on /clock (recorded time)")
    parser.add_argument("--start-offset", type=nonnegative_float, default=0.0, metavar="S",
                        help="skip the first S seconds of the bag")
    parser.add_argument("--delay", type=nonnegative_float, default=DEFAULT_DELAY, metavar="S",
                        help="wait S seconds after creating the publishers, for discovery "
                             f"(default {DEFAULT_DELAY:g})")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    bag: Path = args.bag
    if not bag.is_dir() or not (bag / "metadata.yaml").is_file():
        print(f"play_bag: {bag}: not a bag folder (expected a folder with metadata.yaml)",
              file=sys.stderr)
        return 2
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("bag_player", context=context)
    player: BagPlayer | None = None
    try:
        try:
            player = BagPlayer(node, bag, topics=args.topics, rate=args.rate,
                               start_offset=args.start_offset, loop=args.loop, clock=args.clock)
        except PlaybackError as error:
            print(f"play_bag: {error}", file=sys.stderr)
            return 2
        except Exception as error:  # rosbags raises several kinds for a broken bag
            print(f"play_bag: {bag}: cannot read the bag: {error}", file=sys.stderr)
            return 2
        timing = player.timing
        print(f"play_bag: {len(player.publishers)} topics, {timing.span:.1f} s of bag time at "
              f"rate {args.rate:g}{' (loop)' if args.loop else ''}"
              f"{', publishing /clock' if args.clock else ''}", flush=True)
        for topic, reason in player.stats.skipped.items():
            print(f"play_bag: skipped {topic}: {reason}", file=sys.stderr)
        time.sleep(args.delay)  # discovery; nothing to wait on from here
        stats = player.play()
        print(f"play_bag: published {stats.total} messages"
              + (f" and {stats.clock_ticks} clock ticks" if args.clock else "")
              + f"; largest lag behind schedule {stats.max_lag * 1e3:.0f} ms")
    except (KeyboardInterrupt, ExternalShutdownException):
        if player is not None:
            print(f"\nplay_bag: stopped after {player.stats.total} messages", file=sys.stderr)
    finally:
        if player is not None and player.stats.undecodable:
            undecodable = player.stats.undecodable
            print(f"play_bag: skipped {undecodable.total} messages that could not be decoded "
                  f"(not published): {'; '.join(undecodable.lines(player.timing.bag_start_ns))}")
        if player is not None:
            player.close()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return 0


if __name__ == "__main__":
    sys.exit(main())
