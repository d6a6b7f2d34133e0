"""``metadata.yaml`` of a bag folder, built from the summaries of its MCAP splits.

rosbag2 (format version 9, Jazzy) describes a bag folder in ``metadata.yaml``:
the storage files in recording order (``relative_file_paths``, and ``files`` with
each file's start [ns since epoch], duration [ns] and message count), every topic
once with its type, serialization format, offered QoS profiles, type hash and
message count, and the totals. Everything in it is in the splits too: the summary
of an MCAP split holds the statistics (start, end, messages per channel) and the
channels, whose metadata keep ``offered_qos_profiles`` and ``topic_type_hash`` as
rosbag2 stores them. So the metadata is written from the splits, never kept by
hand: after a recording, after a restart into the folder, after a recovery.

Time spans follow rosbag2: duration = last stamp - first stamp [ns].
"""

from __future__ import annotations

import os
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader

from .errors import SplitIncompleteError
from .mcap_write import MAGIC

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9
"""rosbag2 metadata format version of ROS 2 Jazzy."""
ROS_DISTRO = "jazzy"
QOS_KEY = "offered_qos_profiles"
"""Channel metadata key of the publishers' QoS (YAML text), as rosbag2 writes it."""
TYPE_HASH_KEY = "topic_type_hash"
"""Channel metadata key of the type's RIHS01 hash, as rosbag2 writes it."""


@dataclass(frozen=True)
class TopicCount:
    """One topic of a split: what ``topics_with_message_count`` lists.

    :ivar offered_qos: the publishers' QoS profiles as stored in the channel (YAML text).
    """

    name: str
    msgtype: str
    serialization_format: str
    offered_qos: str
    type_hash: str
    message_count: int

    @property
    def key(self) -> tuple[str, str, str, str, str]:
        """Topics of two splits are one entry when all but the count agree."""
        return (self.name, self.msgtype, self.serialization_format, self.offered_qos,
                self.type_hash)


@dataclass(frozen=True)
class SplitInfo:
    """The summary of one complete split.

    :ivar start_ns: stamp of its first message [ns since epoch]; 0 when it has none.
    :ivar end_ns: stamp of its last message [ns since epoch]; 0 when it has none.
    """

    file: Path
    start_ns: int
    end_ns: int
    message_count: int
    topics: tuple[TopicCount, ...]


def read_split(file: Path) -> SplitInfo:
    """The summary of the MCAP split ``file`` (read with the ``mcap`` library).

    :raises SplitIncompleteError: when the file has no footer, summary or statistics,
        as a split whose writer was killed.
    """
    try:
        with file.open("rb") as stream:
            if file.stat().st_size < 2 * len(MAGIC) or _tail(stream) != MAGIC:
                raise SplitIncompleteError(f"{file}: no footer (its writer did not finish it)")
            stream.seek(0)
            summary = make_reader(stream).get_summary()
    except (McapError, OSError, struct.error, ValueError) as error:
        raise SplitIncompleteError(
            f"{file}: no readable summary ({error or type(error).__name__})"
        ) from error
    if summary is None or summary.statistics is None:
        raise SplitIncompleteError(f"{file}: no summary statistics")
    stats = summary.statistics
    topics = []
    for channel in summary.channels.values():
        schema = summary.schemas.get(channel.schema_id)
        topics.append(TopicCount(
            name=channel.topic,
            msgtype=schema.name if schema is not None else "",
            serialization_format=channel.message_encoding,
            offered_qos=channel.metadata.get(QOS_KEY, ""),
            type_hash=channel.metadata.get(TYPE_HASH_KEY, ""),
            message_count=int(stats.channel_message_counts.get(channel.id, 0)),
        ))
    count = int(stats.message_count)
    return SplitInfo(
        file=file,
        start_ns=int(stats.message_start_time) if count else 0,
        end_ns=int(stats.message_end_time) if count else 0,
        message_count=count,
        topics=tuple(topics),
    )


def _tail(stream: BinaryIO) -> bytes:
    stream.seek(-len(MAGIC), os.SEEK_END)
    return stream.read(len(MAGIC))


def in_time_order(splits: Sequence[SplitInfo]) -> list[SplitInfo]:
    """Splits ordered by their first stamp (empty ones first), as readers read them."""
    return sorted(splits, key=lambda s: (s.start_ns, s.file.name))


def bag_metadata(splits: Sequence[SplitInfo]) -> dict[str, Any]:
    """The ``metadata.yaml`` content of a folder holding ``splits`` (any order)."""
    ordered = in_time_order(splits)
    merged: dict[tuple[str, str, str, str, str], int] = {}
    first: dict[tuple[str, str, str, str, str], TopicCount] = {}
    for split in ordered:
        for topic in split.topics:
            merged[topic.key] = merged.get(topic.key, 0) + topic.message_count
            first.setdefault(topic.key, topic)
    full = [s for s in ordered if s.message_count]
    start = min((s.start_ns for s in full), default=0)
    end = max((s.end_ns for s in full), default=0)
    info: dict[str, Any] = {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": end - start},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(s.message_count for s in ordered),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": topic.name,
                    "type": topic.msgtype,
                    "serialization_format": topic.serialization_format,
                    "offered_qos_profiles": yaml.safe_load(topic.offered_qos) or [],
                    "type_description_hash": topic.type_hash,
                },
                "message_count": merged[key],
            }
            for key, topic in first.items()
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [s.file.name for s in ordered],
        "files": [
            {
                "path": s.file.name,
                "starting_time": {"nanoseconds_since_epoch": s.start_ns},
                "duration": {"nanoseconds": s.end_ns - s.start_ns},
                "message_count": s.message_count,
            }
            for s in ordered
        ],
        "custom_data": None,
        "ros_distro": ROS_DISTRO,
    }
    return {"rosbag2_bagfile_information": info}


def write_metadata(bag: Path, splits: Sequence[SplitInfo]) -> Path:
    """(Re)write ``bag/metadata.yaml`` for ``splits``, atomically (temporary file, rename).

    :return: the path written.
    """
    path = bag / METADATA_FILE
    tmp = path.with_suffix(".yaml.tmp")
    try:
        with tmp.open("w", encoding="utf-8") as stream:
            yaml.safe_dump(bag_metadata(splits), stream, default_flow_style=False,
                           sort_keys=False)
            stream.flush()
            os.fsync(stream.fileno())
    except BaseException:  # a full disk: the old metadata.yaml (if any) stays, no .tmp
        tmp.unlink(missing_ok=True)
        raise
    tmp.replace(path)
    return path


def metadata_is_current(bag: Path, splits: Sequence[SplitInfo]) -> bool:
    """Whether ``bag/metadata.yaml`` lists exactly ``splits`` with their counts.

    Only what a reader relies on is compared (the files, the messages per file, per
    topic and in all), so a complete bag written by another rosbag2 writer counts as
    current although its other fields are formatted differently.
    """
    try:
        found = yaml.safe_load((bag / METADATA_FILE).read_text())["rosbag2_bagfile_information"]
        return _facts(found) == _facts(bag_metadata(splits)["rosbag2_bagfile_information"])
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError):
        return False


def _facts(info: dict[str, Any]) -> tuple[object, ...]:
    per_topic: dict[str, int] = {}
    for entry in info["topics_with_message_count"]:
        name = str(entry["topic_metadata"]["name"])
        per_topic[name] = per_topic.get(name, 0) + int(entry["message_count"])
    files = [(str(f["path"]), int(f["message_count"])) for f in info.get("files") or []]
    return ([str(p) for p in info["relative_file_paths"]], files, int(info["message_count"]),
            per_topic)
