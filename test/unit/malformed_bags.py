"""Malformed messages in bags, for the tests of every bag reader.

Any process on a run's domain can publish any bytes on a topic (rclpy's
``publisher.publish(some_bytes)``), and the recorder stores the serialized buffer
as it came. Imported by the test modules as a plain module, like
:mod:`synthetic_runs`:

* :func:`malformed_variants`: what a broken or hostile publisher sends, made from
  one well-formed message of the topic: cut in half, cut in its last field, random
  bytes behind a valid header, random bytes, and a valid-length buffer whose first
  string (``header.frame_id``) claims more bytes than the message has;
* :func:`with_malformed`: a copy of a bag with such messages added on some topics,
  between its own, so a reader that skips them must read exactly the original.
"""

from __future__ import annotations

import random
import shutil
import struct
from collections.abc import Sequence
from pathlib import Path

from rosbags.highlevel import AnyReader

from qf_bag.typestore import qf_typestore
from qf_bag.writer import BagWriter

FRAME_ID_LENGTH_AT = 12
"""Offset of ``header.frame_id``'s length in a message that starts with a Header: the
4-byte CDR header, then the stamp's sec and nanosec."""
ROUNDS = 2
"""How many times each variant is added on a topic."""


def malformed_variants(raw: bytes, rng: random.Random) -> list[bytes]:
    """Five malformed messages made from the well-formed ``raw`` (a message with a Header)."""
    bad_length = bytearray(raw)
    struct.pack_into("<I", bad_length, FRAME_ID_LENGTH_AT, 0x7FFF_FFF0)
    return [
        raw[:len(raw) // 2],
        raw[:len(raw) - 9],  # the last field cut: everything read before it is intact
        b"\x00\x01\x00\x00" + rng.randbytes(len(raw) - 4),
        rng.randbytes(rng.randrange(1, 2 * len(raw))),
        bytes(bad_length),
    ]


def with_malformed(clean: Path, out: Path, topics: Sequence[str],
                   seed: int = 18) -> dict[str, int]:
    """Copy the bag ``clean`` to ``out`` with malformed messages added on ``topics``.

    Each topic gets :data:`ROUNDS` times every variant of :func:`malformed_variants`,
    spread over its messages (each one nanosecond after one of them); the bag's other
    files (``mission.yaml``) are copied too.

    :return: topic -> malformed messages added.
    """
    rng = random.Random(seed)
    store = qf_typestore()
    items: list[tuple[int, int, str, bytes]] = []  # (time, order, topic, data)
    kinds: dict[str, tuple[str, tuple[object, ...]]] = {}
    with AnyReader([clean]) as reader:
        for c in reader.connections:
            kinds.setdefault(c.topic, (c.msgtype, tuple(c.ext.offered_qos_profiles)))
        for connection, t_ns, raw in reader.messages():
            items.append((t_ns, len(items), connection.topic, bytes(raw)))
    added: dict[str, int] = {}
    for topic in topics:
        own = [(t_ns, data) for t_ns, _, name, data in items if name == topic]
        bad = [v for _ in range(ROUNDS) for v in malformed_variants(own[0][1], rng)]
        for k, data in enumerate(bad):
            t_ns = own[(k + 1) * len(own) // (len(bad) + 1)][0] + 1
            items.append((t_ns, len(items), topic, data))
        added[topic] = len(bad)
    with BagWriter(out, store) as bag:
        for t_ns, _, topic, data in sorted(items):
            if not bag.has_topic(topic):
                msgtype, qos = kinds[topic]
                bag.add_topic(topic, msgtype, qos)  # type: ignore[arg-type]
            bag.write(topic, t_ns, data)
    for extra in clean.iterdir():
        if extra.is_file() and extra.suffix == ".yaml" and extra.name != "metadata.yaml":
            shutil.copyfile(extra, out / extra.name)
    return added
