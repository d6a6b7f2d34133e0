"""What the ``/recorder`` node (:mod:`qf_bag.recorder_node`) is set with, and how it stops.

Its parameters are one table (:class:`RecorderSettings`, :mod:`qf_ros.parameters`). On
a full disk it stops its split where it is (:func:`stop_split`): finished in the room
its writer kept for that, or, when even that fails, cut short after its last whole
chunk for ``tools/recover_bag.py`` to rebuild. This module does not import rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass

from qf_core.subscriptions import RecorderSubscriptions
from qf_ros.parameters import setting

from .rolling import RollingBag


@dataclass(frozen=True)
class RecorderSettings:
    """Parameters of the recorder (see :mod:`qf_ros.parameters`)."""

    bag_path: str = setting(
        "", "bag folder to create (must not exist, unless append is set)")
    append: bool = setting(
        False, "record into the existing bag folder bag_path as its next split "
        "(a recorder restarted during its run)")
    exclude_topics: tuple[str, ...] = setting(
        ("/rosout", "/parameter_events", "/lockstep/ack", "/lockstep/step"),
        "topics never recorded (the lockstep barrier's traffic is not flight data)",
        read_only=False)
    max_bag_duration: float = setting(
        600.0, "log time one split of the bag spans before the next begins, as rosbag2's "
        "--max-bag-duration (bounds each file and what its writer holds) [s; the "
        "recorder's clock]; 0: one split", range=(0.0, 1e9))
    discovery_period: float = setting(
        0.25, "how often the graph is scanned for new topics [s; wall clock]",
        read_only=False)

    def subscriptions(self) -> RecorderSubscriptions:
        """What this recorder subscribes to (:mod:`qf_core.subscriptions`): every topic
        but ``exclude_topics``."""
        return RecorderSubscriptions(frozenset(self.exclude_topics))


def stop_split(bag: RollingBag, error: OSError) -> str:
    """Stop the split ``bag`` is writing after ``error`` (a full disk); what it kept.

    :return: the line to log: the split, the error, the messages and bytes kept, up to
        which time [s; the recorder's clock], and whether the split was closed readable
        or cut short.
    """
    try:
        bag.writer.stop(error)
        closed = "closed, readable up to there"
    except OSError as again:
        closed = (f"cut short after its last whole chunk ({again}); tools/recover_bag.py "
                  "rebuilds it on a disk with room")
    messages, size = bag.writer.kept
    end = (bag.writer.end_ns or 0) * 1e-9
    return (f"disk full at {bag.writer.split}: recording stopped ({error}); kept {messages} "
            f"messages ({size} bytes) up to t = {end:.2f} s of its clock, the split {closed}")
