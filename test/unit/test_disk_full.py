"""qf_bag on a disk that fills up: files closed readable, nothing half-written left behind.

Every test writes on a real tmpfs (the ``tmpfs`` fixture of ``test/conftest.py``:
root only), so the disk is really full: no fake writer.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from qf_bag.errors import DiskFullError
from qf_bag.join import JoinStatus, join_bag, keep_unjoined
from qf_bag.metadata import read_split
from qf_bag.recovery import recover_split
from qf_bag.typestore import qf_typestore
from qf_bag.writer import STOPPED_RECORD, BagWriter, PartWriter, TopicWriter
from qf_plant_sim.conversions import OdometryWriter

ODOM = "/formation1/quad1/odom"
ODOM_TYPE = "nav_msgs/msg/Odometry"
LEFT_BEHIND = (".recovering", ".joining", ".reserve", ".tmp")


def fill(writer: TopicWriter, count: int, seed: int = 1) -> OSError | None:
    """Write up to ``count`` odometry messages 10 ms apart; the error that stopped them."""
    encode = OdometryWriter(1).encode
    rng = np.random.default_rng(seed)
    writer.add_topic(ODOM, ODOM_TYPE)
    for k in range(count):
        try:
            writer.write(ODOM, k * 10_000_000, encode(rng.normal(size=12), k))
        except OSError as error:
            return error
    return None


def left_behind(folder: Path) -> list[str]:
    return [p.name for p in folder.rglob("*") if p.name.endswith(LEFT_BEHIND)]


def test_a_split_that_fills_the_disk_is_closed_readable_up_to_its_last_chunk(
        tmpfs: Callable[[str], Path]) -> None:
    bag = tmpfs("384k") / "bag"
    writer = BagWriter(bag, qf_typestore())
    error = fill(writer, 20_000)  # about 14 MB of odometry: far more than the disk holds
    assert error is not None and error.errno == 28
    writer.stop(error)
    messages, size = writer.kept
    assert 0 < messages < 20_000 and writer.split.stat().st_size >= size
    info = read_split(writer.split)  # a summary: complete
    assert info.message_count == messages
    with writer.split.open("rb") as stream:
        stopped = [m for m in make_reader(stream).iter_metadata() if m.name == STOPPED_RECORD]
    assert stopped and stopped[0].metadata["messages"] == str(messages)
    assert "No space left" in stopped[0].metadata["reason"]
    with AnyReader([bag]) as reader:
        assert reader.message_count == messages
    assert not left_behind(bag)


def test_no_room_for_a_writer_and_its_reserve_is_a_disk_full_error(
        tmpfs: Callable[[str], Path]) -> None:
    disk = tmpfs("64k")
    with pytest.raises(DiskFullError, match="no room to record"):
        PartWriter(disk / "bag", "container_formation1", qf_typestore())
    assert not list((disk / "bag" / "parts").glob("*.mcap")) and not left_behind(disk)


def test_a_join_without_room_keeps_every_file_as_a_split_of_the_bag(
        tmpfs: Callable[[str], Path]) -> None:
    bag = tmpfs("768k") / "bag"
    with BagWriter(bag, qf_typestore()) as split:
        fill(split, 300)
    with PartWriter(bag, "container_formation1", qf_typestore()) as part:
        fill(part, 300, seed=2)
    room = shutil.disk_usage(bag).free
    (bag.parent / "filler").write_bytes(b"\0" * (room - (40 << 10)))  # room for metadata only
    with pytest.raises(DiskFullError, match="no room to join its 2 files"):
        join_bag(bag)
    assert not left_behind(bag)
    report = keep_unjoined(bag)
    assert report.status is JoinStatus.UNJOINED and report.message_count == 600
    assert sorted(p.name for p in bag.glob("*.mcap")) == ["bag_0.mcap", "bag_1.mcap"]
    assert not (bag / "parts").exists()
    with AnyReader([bag]) as reader:
        assert reader.message_count == 600
    (bag.parent / "filler").unlink()  # with room again, the same bag joins
    assert join_bag(bag).message_count == 600


def test_a_rebuild_without_room_leaves_the_original_and_no_half_written_file(
        tmpfs: Callable[[str], Path], tmp_path: Path) -> None:
    scratch = tmp_path / "scratch"
    with PartWriter(scratch, "container_formation1", qf_typestore()) as part:
        fill(part, 400)
    cut = part.file.read_bytes()[:-200]  # its summary gone: cut short by a crash
    disk = tmpfs("256k")
    original = disk / "cut_0.mcap"
    original.write_bytes(cut)
    room = shutil.disk_usage(disk).free
    (disk / "filler").write_bytes(b"\0" * (room - (8 << 10)))
    with pytest.raises(DiskFullError, match="no room to rebuild it"):
        recover_split(original)
    assert original.read_bytes() == cut and not left_behind(disk)
