"""Read a qf bag with an independent reader (rosbags' AnyReader).

Types come from the definitions embedded in the bag, so no workspace is needed.
A bag of several splits (a recorder restarted into its run) reads as one: the
splits are listed in ``metadata.yaml`` in time order (:mod:`qf_bag.metadata`),
and a topic whose publishers' QoS changed between splits, listed once per QoS,
is counted once.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader

from .errors import BagError


@dataclass(frozen=True)
class BagMessage:
    """One decoded message: topic, ROS type, receive time [ns] and the message."""

    topic: str
    msgtype: str
    timestamp_ns: int
    message: Any


def topics(path: Path) -> dict[str, tuple[str, int]]:
    """Topic -> (type, message count) of the bag at ``path``, over all its splits."""
    found: dict[str, tuple[str, int]] = {}
    with _open(path) as reader:
        for c in reader.connections:
            found[c.topic] = (c.msgtype, found.get(c.topic, (c.msgtype, 0))[1] + c.msgcount)
    return found


def read_messages(path: Path, topic_filter: Iterable[str] | None = None) -> Iterator[BagMessage]:
    """Decoded messages of ``path`` in receive-time order, optionally only some topics."""
    wanted = set(topic_filter) if topic_filter is not None else None
    with _open(path) as reader:
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        for connection, timestamp, raw in reader.messages(connections=connections):
            yield BagMessage(
                connection.topic,
                connection.msgtype,
                timestamp,
                reader.deserialize(raw, connection.msgtype),
            )


def _open(path: Path) -> AnyReader:
    if not (path / "metadata.yaml").is_file():
        raise BagError(f"{path}: not a rosbag2 bag (no metadata.yaml)")
    return AnyReader([path])  # opened and closed by ``with``
