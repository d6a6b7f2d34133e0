"""Write serialized ROS 2 messages to a rosbag2 bag with MCAP storage.

Messages are written as they arrived (CDR bytes, no re-encoding); every topic's
type definition is embedded so ``ros2 bag info``, Foxglove, ``rosbags`` and
``mcap`` read the bag without qf_interfaces installed.
"""

from __future__ import annotations

from pathlib import Path
from types import TracebackType

from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys.store import Typestore

from .errors import BagExistsError, BagTypeError


class BagWriter:
    """A rosbag2/MCAP bag open for writing; a context manager that always closes.

    :param path: bag folder to create; it must not exist.
    :param typestore: definitions of every type that will be written.
    :raises BagExistsError: when ``path`` exists.
    """

    def __init__(self, path: Path, typestore: Typestore) -> None:
        if path.exists():
            raise BagExistsError(f"{path} exists already; a recording never overwrites a bag")
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._typestore = typestore
        self._writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections: dict[str, Connection] = {}
        self.message_count = 0

    def add_topic(self, topic: str, msgtype: str, qos: tuple[Qos, ...] = ()) -> None:
        """Register ``topic`` of ROS type ``msgtype`` (``pkg/msg/Type``) once.

        :raises BagTypeError: when the type has no definition in the typestore.
        """
        if topic in self._connections:
            return
        if msgtype not in self._typestore.fielddefs:
            raise BagTypeError(f"{topic}: no definition for type {msgtype}")
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self._typestore, offered_qos_profiles=list(qos)
        )

    def has_topic(self, topic: str) -> bool:
        return topic in self._connections

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Append one serialized message received at ``timestamp_ns`` [ns, recorder clock]."""
        self._writer.write(self._connections[topic], timestamp_ns, data)
        self.message_count += 1

    def close(self) -> None:
        """Finish the MCAP file and write ``metadata.yaml``; safe to call twice."""
        if self._writer.storage is not None:
            self._writer.close()
            self._writer.storage = None

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()
