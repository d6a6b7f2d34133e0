"""The ``/recorder`` node: every topic of the run into one rosbag2/MCAP bag.

It discovers topics as they appear (like ``ros2 bag record --all``), subscribes
with a QoS compatible with their publishers and writes the serialized messages
as they arrive, stamped with the recorder's clock (sim time when
``use_sim_time`` is set). The bag is closed, and so complete and readable, when
the node is destroyed: normal end, Ctrl-C or SIGTERM. Killed instead, it loses
at most the last chunk (:class:`qf_bag.writer.ChunkPolicy`) and
``tools/recover_bag.py`` rebuilds the rest; restarted with ``append`` set, it
records the next split of the same bag. On a full disk it stops recording, closes
its split in the room its writer kept for that (:mod:`qf_bag.writer`), logs what it
kept and exits with :data:`~qf_bag.errors.DISK_FULL_EXIT`, which the run does not
respawn: recording is not flight-critical. Topics are discovered on the wall
clock: a lockstep run holds sim time until the recorder has subscribed and, when
restarted, until it announces on ``/lockstep/ack`` that its readers are matched
and it has the time.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.subscription import Subscription

from qf_interfaces.msg import LockstepAck
from qf_lockstep.node_side import LOCKSTEP_QOS
from qf_lockstep.protocol import ACK_TOPIC
from qf_ros.lean_node import LeanNode
from qf_ros.lifecycle import run_node
from qf_ros.parameters import declare_settings

from .conversions import bag_qos, message_class, recorder_announcement, subscription_qos
from .errors import DISK_FULL_EXIT, BagTypeError, DiskFullError, is_disk_full
from .recording import RecorderSettings, stop_split
from .rolling import RollingBag
from .typestore import qf_typestore


class Recorder(LeanNode):
    """Record the graph's topics to ``bag_path``."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder", **kwargs)
        s = declare_settings(self, RecorderSettings)
        bag_path, period, self._subscribes = s.bag_path, s.discovery_period, s.subscriptions()
        if not bag_path:
            raise ValueError("recorder: parameter bag_path is required (the bag folder to create)")
        try:
            self._bag = RollingBag(Path(bag_path), qf_typestore(), append=s.append,
                                   max_duration_ns=round(s.max_bag_duration * 1e9))
        except DiskFullError as error:  # refused like a bad parameter: nothing recorded
            raise ValueError(f"recorder: {error}") from error
        # a recorder restarted into a running sim-time run records from its first /clock
        self._wait_for_clock = s.append and bool(self.get_parameter("use_sim_time").value)
        self._recorded: dict[str, Subscription] = {}
        self._refused: set[str] = set()
        self._stopped = False  # by a full disk
        self.exit_status = 0  #: the process's (:func:`qf_ros.lifecycle.run_node`)
        # restarted into a lockstep run: it tells the clock, which holds for it, once it records
        self._announce = (self.create_publisher(LockstepAck, ACK_TOPIC, LOCKSTEP_QOS)
                          if self._wait_for_clock else None)
        self._discover()
        self.create_timer(float(period), self._discover,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"recording to {self._bag.writer.split}")

    @property
    def bag(self) -> RollingBag:
        """The bag being written (its split in progress: ``bag.writer``)."""
        return self._bag

    def _discover(self) -> None:
        if self._stopped:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded or topic not in self._subscribes or topic in self._refused:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # seen only through a subscriber: no data to record yet
            msgtype = types[0]
            try:
                cls = message_class(msgtype)
                qos = subscription_qos(publishers)
                offered = tuple(bag_qos(p.qos_profile) for p in publishers)
                self._bag.add_topic(topic, msgtype, offered)
            except BagTypeError as error:
                self._refused.add(topic)
                self.get_logger().warning(f"not recording {topic}: {error}")
                continue
            except OSError as error:
                self._stop(error)
                return
            self._recorded[topic] = self.create_subscription(
                cls, topic, partial(self._on_message, topic), qos, raw=True
            )
        self._announce_when_recording()

    def _announce_when_recording(self) -> None:
        """Restarted on sim time: once every recorded topic's reader is matched with a
        publisher and a /clock has come, say so on the lockstep acknowledgements."""
        if self._announce is None or self._announce.get_subscription_count() == 0:
            return
        now = self.get_clock().now()
        if now.nanoseconds == 0 or not self._recorded or any(
                sub.get_publisher_count() == 0 and self.count_publishers(topic) > 0
                for topic, sub in self._recorded.items()):
            return
        self._announce.publish(recorder_announcement(now.to_msg()))
        self._announce = None

    def _on_message(self, topic: str, data: bytes) -> None:
        stamp = self.get_clock().now().nanoseconds
        if self._stopped or (stamp == 0 and self._wait_for_clock):
            return  # stopped, or appended on sim time with no /clock yet (0 goes back in time)
        self._wait_for_clock = False
        try:
            self._bag.write(topic, stamp, data)
        except OSError as error:
            self._stop(error)

    def _stop(self, error: OSError) -> None:
        """A write failed: on a full disk, close what was kept and end the process with
        :data:`DISK_FULL_EXIT`; any other error is a fault of its own."""
        if not is_disk_full(error):
            raise error
        self._stopped = True
        self.get_logger().error(
            f"{stop_split(self._bag, error)}; exiting with status {DISK_FULL_EXIT} (stopped: "
            "disk full, not respawned)")
        self.exit_status = DISK_FULL_EXIT
        self.context.try_shutdown()

    def destroy_node(self) -> None:
        self._bag.close()
        self.get_logger().info(
            f"bag closed: {self._bag.path} ({self._bag.message_count} messages, "
            f"{len(self._recorded)} topics, {self._bag.splits} split(s) this time)"
        )
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(Recorder, args)


if __name__ == "__main__":
    raise SystemExit(main())
