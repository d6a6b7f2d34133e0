"""Read a qf bag with an independent reader (rosbags' AnyReader).

Types come from the definitions embedded in the bag, so no workspace is needed.
A bag of several splits (a recorder restarted into its run) reads as one: the
splits are listed in ``metadata.yaml`` in time order (:mod:`qf_bag.metadata`),
and a topic whose publishers' QoS changed between splits, listed once per QoS,
is counted once.

A message rosbags cannot deserialize (any process may publish any bytes, and
the recorder stores them as they came) is skipped, and counted when the caller
passes a :class:`~qf_bag.columns.SkippedMessages`. :func:`well_formed` keeps
the messages of a stream of serialized ones that :mod:`qf_bag.columns` can
decode, for a reader that never decodes them itself (``tools/play_bag.py``).
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.serde import SerdeError
from rosbags.typesys.store import Typestore

from .columns import SkippedMessages, decode_batch
from .errors import BagError

LOOKAHEAD = 1024
"""Messages :func:`well_formed` checks together (the longer, the fewer numpy calls a message)."""
UNDECODABLE = (AnyReaderError, SerdeError, struct.error, ValueError, IndexError, OverflowError)
"""What rosbags' deserializer raises on bytes that are not the message they claim to be."""

RawMessage = tuple[str, str, int, bytes]
"""(topic, ROS type, receive time [ns since epoch], serialized CDR) of one message."""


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


def read_messages(path: Path, topic_filter: Iterable[str] | None = None,
                  skipped: SkippedMessages | None = None) -> Iterator[BagMessage]:
    """Decoded messages of ``path`` in receive-time order, optionally only some topics.

    :param skipped: counts the messages that cannot be deserialized (they are skipped
        whether or not it is given).
    """
    wanted = set(topic_filter) if topic_filter is not None else None
    with _open(path) as reader:
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        for connection, timestamp, raw in reader.messages(connections=connections):
            try:
                message = reader.deserialize(raw, connection.msgtype)
            except UNDECODABLE as error:
                if skipped is not None:
                    skipped.add(connection.topic, timestamp, str(error))
                continue
            yield BagMessage(connection.topic, connection.msgtype, timestamp, message)


def well_formed(typestore: Typestore, messages: Iterable[RawMessage],
                skipped: SkippedMessages | None = None,
                lookahead: int = LOOKAHEAD) -> Iterator[RawMessage]:
    """The ``messages`` :mod:`qf_bag.columns` can decode, in their order; the others skipped.

    Messages are checked ``lookahead`` at a time, type by type, so the first comes
    only once its group is read.

    :param typestore: holds the definitions of the messages' types (the bag's).
    :param skipped: counts the messages skipped, per topic.
    """
    group: list[RawMessage] = []
    for message in messages:
        group.append(message)
        if len(group) >= lookahead:
            yield from _checked(typestore, group, skipped)
            group = []
    yield from _checked(typestore, group, skipped)


def _checked(typestore: Typestore, group: list[RawMessage],
             skipped: SkippedMessages | None) -> list[RawMessage]:
    """The messages of ``group`` that decode, in order; the others counted in ``skipped``."""
    of_type: dict[str, list[int]] = {}
    for k, (_, msgtype, _, _) in enumerate(group):
        of_type.setdefault(msgtype, []).append(k)
    good = np.ones(len(group), dtype=bool)
    for msgtype, index in of_type.items():
        batch = decode_batch(typestore, msgtype, [group[k][3] for k in index], ())
        bad = np.asarray(index)[~batch.decoded].tolist()
        good[bad] = False
        for k, reason in zip(bad, batch.reasons):
            if skipped is not None:
                skipped.add(group[k][0], group[k][2], reason)
    return [m for m, keep in zip(group, good.tolist()) if keep]


def _open(path: Path) -> AnyReader:
    if not (path / "metadata.yaml").is_file():
        raise BagError(f"{path}: not a rosbag2 bag (no metadata.yaml)")
    return AnyReader([path])  # opened and closed by ``with``
