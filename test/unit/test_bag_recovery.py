"""Bags that survive a crash: small chunks, recovery of a cut-short split, splits.

A known run is written with :class:`qf_bag.writer.BagWriter` (odometry at 100 Hz
and agent status at 10 Hz for 6 s, chunks of at most 0.5 s), its ``.mcap`` is cut
at byte offsets found with the ``mcap`` library's own index (mid-chunk, inside a
record header, inside a message index, right after the file header, at a record
boundary, in the summary, zero bytes), ``metadata.yaml`` is deleted, and the bag
is recovered. The result is read with both independent readers, rosbags'
``AnyReader`` over the folder and ``mcap.reader.make_reader`` over the file, and
compared with what was written: the recovered messages are exactly the first n
written, in order, with the same fields, and n covers every chunk that ended
before the cut, so what is lost lies within one chunk of the cut (0.5 s of
recorder time, plus one message interval).
"""

from __future__ import annotations

import importlib.util
import shutil
import struct
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from qf_bag.errors import BagExistsError, BagInUseError, NotABagError
from qf_bag.reader import read_messages, topics
from qf_bag.recovery import SplitStatus, recover_bag
from qf_bag.splits import next_split, split_files, split_path
from qf_bag.typestore import qf_typestore
from qf_bag.writer import BagWriter, ChunkPolicy

ROOT = Path(__file__).resolve().parents[2]
START_NS = 1_765_700_000_000_000_000  # bag start [ns since epoch]
SECONDS = 6.0  # length of the known run [s]
ODOM_HZ, STATUS_HZ = 100, 10
PERIOD_NS = 500_000_000  # chunk period of the test policy [ns]
ODOM, STATUS = "/formation1/quad1/odom", "/formation1/quad1/status"
ODOM_TYPE, STATUS_TYPE = "nav_msgs/msg/Odometry", "qf_interfaces/msg/AgentStatus"
NEVER = QosTime(0, 0)
SENSOR_QOS = Qos(QosHistory.KEEP_LAST, 5, QosReliability.BEST_EFFORT, QosDurability.VOLATILE,
                 NEVER, NEVER, QosLiveliness.AUTOMATIC, NEVER, False)
STORE = qf_typestore()


def policy(compression: str = "zstd") -> ChunkPolicy:
    return ChunkPolicy(period_ns=PERIOD_NS, compression=compression, sync=False)


@dataclass(frozen=True)
class Sent:
    """One message as written: topic, stamp [ns] and the field that identifies it."""

    topic: str
    stamp_ns: int
    value: float


def _odom(value: float, stamp_ns: int) -> bytes:
    types = STORE.types
    msg = types[ODOM_TYPE](
        header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9,
                                                       nanosec=stamp_ns % 10**9),
            frame_id="world"),
        child_frame_id="quad1/base_link",
        pose=types["geometry_msgs/msg/PoseWithCovariance"](
            pose=types["geometry_msgs/msg/Pose"](
                position=types["geometry_msgs/msg/Point"](x=value, y=-value, z=10.0),
                orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)),
            covariance=np.zeros(36)),
        twist=types["geometry_msgs/msg/TwistWithCovariance"](
            twist=types["geometry_msgs/msg/Twist"](
                linear=types["geometry_msgs/msg/Vector3"](x=1.0, y=0.0, z=0.0),
                angular=types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)),
            covariance=np.zeros(36)),
    )
    return bytes(STORE.serialize_cdr(msg, ODOM_TYPE))


def _status(value: float) -> bytes:
    types = STORE.types
    point = types["geometry_msgs/msg/Point"](x=value, y=0.0, z=10.0)
    vector = types["geometry_msgs/msg/Vector3"](x=value, y=0.0, z=0.0)
    msg = types[STATUS_TYPE](
        header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="world"),
        agent=1, formation=1, scheme="servo", command_source="ground_station", mode="tracking",
        station="formation1/ground_station", phase="join", command_age=0.05,
        commanded_position=point, reference=point, position=point, yaw=0.0,
        tracking_error=vector, formation_error=vector, control_effort=value,
        nearest_neighbour=2, nearest_neighbour_distance=20.0, geofence_clamped=False,
        separation_hold=False, refused_inputs=0, refused_unsigned=0,
        refused_bad_signature=0, refused_replayed=0, refused_out_of_window=0,
        odometry_age=0.01, odometry_lost=False, control_rate=100.0, min_stable_rate=17.2,
        law_period=0.01,
    )
    return bytes(STORE.serialize_cdr(msg, STATUS_TYPE))


def known_run(seconds: float = SECONDS, t0_ns: int = START_NS) -> list[Sent]:
    """The messages of the known run, in receive order."""
    sent = [Sent(ODOM, t0_ns + i * 10**9 // ODOM_HZ, float(i))
            for i in range(int(seconds * ODOM_HZ))]
    sent += [Sent(STATUS, t0_ns + i * 10**9 // STATUS_HZ + 1, 1000.0 + i)
             for i in range(int(seconds * STATUS_HZ))]
    return sorted(sent, key=lambda s: s.stamp_ns)


def add_topics(bag: BagWriter) -> None:
    bag.add_topic(ODOM, ODOM_TYPE, (SENSOR_QOS,))
    bag.add_topic(STATUS, STATUS_TYPE)


def write(bag: BagWriter, sent: list[Sent]) -> None:
    for s in sent:
        data = _odom(s.value, s.stamp_ns) if s.topic == ODOM else _status(s.value)
        bag.write(s.topic, s.stamp_ns, data)


def write_bag(path: Path, sent: list[Sent], compression: str = "zstd",
              append: bool = False) -> Path:
    with BagWriter(path, STORE, append=append, policy=policy(compression)) as bag:
        add_topics(bag)
        write(bag, sent)
    return path


def value_of(topic: str, msg: Any) -> float:
    return float(msg.pose.pose.position.x if topic == ODOM else msg.control_effort)


def read_rosbags(bag: Path) -> list[Sent]:
    """The bag folder as rosbags' AnyReader reads it (types from the bag)."""
    with AnyReader([bag]) as reader:
        return [Sent(c.topic, t, value_of(c.topic, reader.deserialize(raw, c.msgtype)))
                for c, t, raw in reader.messages()]


def read_mcap(file: Path) -> tuple[list[Sent], Any]:
    """One split as the ``mcap`` library reads it, with its summary."""
    with file.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        out = [Sent(channel.topic, message.log_time,
                    value_of(channel.topic, STORE.deserialize_cdr(message.data, schema.name)))
               for schema, channel, message in reader.iter_messages()]
    return out, summary


def cut(file: Path, at: int, tail: bytes = b"") -> None:
    data = file.read_bytes()
    file.write_bytes(data[:at] + tail)


@dataclass(frozen=True)
class Layout:
    """Where the records of a complete split lie, from the mcap library's index."""

    header_end: int
    chunks: list[tuple[int, int, int]]  # (start offset, end offset, last stamp)
    summary_start: int
    size: int


def layout(file: Path) -> Layout:
    data = file.read_bytes()
    _, header_length = struct.unpack_from("<BQ", data, 8)
    with file.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    chunks = sorted((c.chunk_start_offset, c.chunk_start_offset + c.chunk_length,
                     c.message_end_time) for c in summary.chunk_indexes)
    # footer: opcode, length, summary_start, summary_offset_start, crc; then the magic
    (summary_start,) = struct.unpack_from("<Q", data, len(data) - 8 - 20)
    return Layout(8 + 9 + header_length, chunks, summary_start, len(data))


def check_recovered(bag: Path, written: list[Sent], complete_until_ns: int) -> list[Sent]:
    """Both readers see the same first n written messages, n covering every whole chunk."""
    by_rosbags = read_rosbags(bag)
    (file,) = split_files(bag)
    by_mcap, summary = read_mcap(file)
    assert by_rosbags == by_mcap
    assert by_rosbags == written[:len(by_rosbags)]
    assert all(s in by_rosbags for s in written if s.stamp_ns <= complete_until_ns)
    assert summary.statistics.message_count == len(by_rosbags)
    counts = {t: c for t, (_, c) in topics(bag).items()}
    assert counts == {t: sum(s.topic == t for s in by_rosbags) for t in (ODOM, STATUS)}
    return by_rosbags


# --------------------------------------------------------------------------
# Small chunks
# --------------------------------------------------------------------------

def test_writer_finishes_chunks_within_the_period(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "run", known_run())
    spans = [(c.message_end_time - c.message_start_time) for c in
             read_mcap(split_path(bag, 0))[1].chunk_indexes]
    assert len(spans) >= SECONDS * 10**9 // PERIOD_NS
    assert max(spans) <= PERIOD_NS


def test_a_killed_writer_leaves_all_but_the_last_period_on_disk(tmp_path: Path) -> None:
    sent = known_run()
    bag = BagWriter(tmp_path / "run", STORE, policy=policy())
    try:
        add_topics(bag)
        write(bag, sent)
        # what a kill -9 leaves: the bytes the kernel has, no summary, no metadata.yaml
        crashed = tmp_path / "crashed"
        crashed.mkdir()
        shutil.copyfile(bag.split, crashed / "crashed_0.mcap")
    finally:
        bag.close()
    report = recover_bag(crashed)
    assert report.splits[0].status is SplitStatus.REBUILT
    recovered = check_recovered(crashed, sent, complete_until_ns=0)
    lost_ns = sent[-1].stamp_ns - recovered[-1].stamp_ns
    assert lost_ns <= PERIOD_NS + 10**9 // ODOM_HZ


def test_chunk_policy_refuses_an_unknown_compression() -> None:
    with pytest.raises(ValueError, match="expected compression one of .* found 'gzip'"):
        ChunkPolicy(compression="gzip")


# --------------------------------------------------------------------------
# Recovery of a split cut short
# --------------------------------------------------------------------------

def _cut_points(lay: Layout) -> dict[str, tuple[int, int]]:
    """Cut offset and the last stamp that must survive it, per kind of cut."""
    mid = len(lay.chunks) // 2
    start, end, _ = lay.chunks[mid]
    before = lay.chunks[mid - 1][2]
    return {
        "mid-chunk": ((start + end) // 2, before),
        "inside a record header": (start + 4, before),
        "inside a message index": (end + 12, lay.chunks[mid][2]),
        "at a record boundary": (end, lay.chunks[mid][2]),
        "in the summary": (lay.summary_start + 10, lay.chunks[-1][2]),
    }


@pytest.mark.parametrize("where", ["mid-chunk", "inside a record header",
                                   "inside a message index", "at a record boundary",
                                   "in the summary"])
@pytest.mark.parametrize("compression", ["zstd", ""])
def test_a_cut_split_is_rebuilt_with_every_message_before_the_cut(
        tmp_path: Path, where: str, compression: str) -> None:
    sent = known_run()
    bag = write_bag(tmp_path / "run", sent, compression)
    file = split_path(bag, 0)
    at, survives_ns = _cut_points(layout(file))[where]
    original = file.read_bytes()[:at]
    cut(file, at)
    (bag / "metadata.yaml").unlink()

    report = recover_bag(bag)

    (split,) = report.splits
    assert split.status is SplitStatus.REBUILT and report.metadata_written
    assert split.kept_as is not None and split.kept_as.read_bytes() == original
    recovered = check_recovered(bag, sent, survives_ns)
    assert split.message_count == len(recovered)
    assert (split.start_ns, split.end_ns) == (recovered[0].stamp_ns, recovered[-1].stamp_ns)
    if where == "mid-chunk" and compression == "":
        assert split.salvaged > 0  # complete messages of the chunk's first half


def test_a_cut_split_keeps_topics_types_and_qos_in_metadata(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "run", known_run())
    before = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    lay = layout(split_path(bag, 0))
    cut(split_path(bag, 0), lay.chunks[-2][1])
    (bag / "metadata.yaml").unlink()
    recover_bag(bag)
    after = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert [t["topic_metadata"] for t in after["topics_with_message_count"]] == \
        [t["topic_metadata"] for t in before["topics_with_message_count"]]
    assert after["relative_file_paths"] == ["run_0.mcap"]
    assert after["message_count"] == after["files"][0]["message_count"] < before["message_count"]
    with AnyReader([bag]) as reader:
        odom = next(c for c in reader.connections if c.topic == ODOM)
        assert odom.ext.offered_qos_profiles == [SENSOR_QOS]
        assert "geometry_msgs/PoseWithCovariance" in odom.msgdef.data


def test_garbage_after_the_cut_is_dropped(tmp_path: Path) -> None:
    sent = known_run()
    bag = write_bag(tmp_path / "run", sent)
    file = split_path(bag, 0)
    lay = layout(file)
    start, end, _ = lay.chunks[3]
    cut(file, (start + end) // 2, tail=b"\0" * 4096)  # a power loss: zeros past the data
    report = recover_bag(bag)
    assert report.splits[0].dropped_bytes >= 4096
    check_recovered(bag, sent, lay.chunks[2][2])


@pytest.mark.parametrize("where", ["zero bytes", "right after the header"])
def test_a_split_with_nothing_readable_is_reported_and_left_alone(
        tmp_path: Path, where: str) -> None:
    bag = write_bag(tmp_path / "run", known_run())
    file = split_path(bag, 0)
    at = 0 if where == "zero bytes" else layout(file).header_end
    cut(file, at)
    (bag / "metadata.yaml").unlink()
    report = recover_bag(bag)
    assert not report.readable and report.message_count == 0
    assert report.splits[0].status is SplitStatus.UNREADABLE
    assert sorted(p.name for p in bag.iterdir()) == ["run_0.mcap"]
    assert file.stat().st_size == at


def test_a_complete_bag_is_reported_complete_and_not_rewritten(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "run", known_run())
    before = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in bag.iterdir()}
    report = recover_bag(bag)
    assert report.complete and report.readable
    assert report.message_count == len(known_run())
    assert {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in bag.iterdir()} == before


def test_stale_metadata_of_complete_splits_is_rewritten(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "run", known_run())
    mcap_before = split_path(bag, 0).read_bytes()
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())
    meta["rosbag2_bagfile_information"]["message_count"] += 5
    (bag / "metadata.yaml").write_text(yaml.safe_dump(meta))
    report = recover_bag(bag)
    assert report.metadata_written and not report.complete
    assert split_path(bag, 0).read_bytes() == mcap_before
    assert len(read_rosbags(bag)) == len(known_run())


# --------------------------------------------------------------------------
# Splits
# --------------------------------------------------------------------------

def test_a_restarted_writer_adds_the_next_split_and_the_bag_reads_in_time_order(
        tmp_path: Path) -> None:
    first = known_run(2.0)
    second = known_run(2.0, t0_ns=START_NS + 5 * 10**9)
    bag = write_bag(tmp_path / "run", first)
    assert next_split(bag) == 1
    write_bag(bag, second, append=True)

    assert [p.name for p in split_files(bag)] == ["run_0.mcap", "run_1.mcap"]
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == ["run_0.mcap", "run_1.mcap"]
    assert [f["message_count"] for f in meta["files"]] == [len(first), len(second)]
    assert meta["message_count"] == len(first) + len(second)
    assert meta["starting_time"]["nanoseconds_since_epoch"] == first[0].stamp_ns
    assert meta["duration"]["nanoseconds"] == second[-1].stamp_ns - first[0].stamp_ns
    assert read_rosbags(bag) == first + second
    stamps = [m.timestamp_ns for m in read_messages(bag)]
    assert stamps == sorted(stamps) and len(stamps) == len(first) + len(second)
    assert topics(bag)[ODOM] == (ODOM_TYPE, sum(s.topic == ODOM for s in first + second))
    assert read_mcap(split_path(bag, 1))[0] == second


def test_a_restart_after_a_crash_rebuilds_the_cut_split_on_close(tmp_path: Path) -> None:
    first = known_run(3.0)
    second = known_run(2.0, t0_ns=START_NS + 5 * 10**9)
    bag = write_bag(tmp_path / "run", first)
    lay = layout(split_path(bag, 0))
    cut(split_path(bag, 0), (lay.chunks[-1][0] + lay.chunks[-1][1]) // 2)
    (bag / "metadata.yaml").unlink()

    with BagWriter(bag, STORE, append=True, policy=policy()) as writer:
        assert writer.split == split_path(bag, 1)
        add_topics(writer)
        write(writer, second)
    assert writer.report is not None
    assert [s.status for s in writer.report.splits] == [SplitStatus.REBUILT,
                                                        SplitStatus.COMPLETE]
    recovered = read_rosbags(bag)
    n_first = len(recovered) - len(second)
    assert recovered == first[:n_first] + second
    assert all(s in recovered for s in first if s.stamp_ns <= lay.chunks[-2][2])


def test_a_bag_being_recorded_is_refused(tmp_path: Path) -> None:
    bag = tmp_path / "run"
    with BagWriter(bag, STORE, policy=policy()) as writer:
        add_topics(writer)
        write(writer, known_run(1.0))
        with pytest.raises(BagInUseError, match="run_0.mcap is being recorded"):
            recover_bag(bag)
        with pytest.raises(BagInUseError, match="being recorded"):
            BagWriter(bag, STORE, append=True)
    assert recover_bag(bag).complete


def test_a_new_recording_never_overwrites_a_bag(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "run", known_run(0.5))
    with pytest.raises(BagExistsError, match="exists already"):
        BagWriter(bag, STORE)


def test_recover_refuses_what_is_not_a_bag(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("x")
    (tmp_path / "empty").mkdir()
    for path in (tmp_path / "missing", tmp_path / "notes.txt", tmp_path / "empty"):
        with pytest.raises(NotABagError):
            recover_bag(path)


# --------------------------------------------------------------------------
# The command line
# --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def cli() -> ModuleType:
    spec = importlib.util.spec_from_file_location("recover_bag_cli",
                                                  ROOT / "tools" / "recover_bag.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_cli_recovers_and_says_what_per_topic(
        tmp_path: Path, cli: ModuleType, capsys: pytest.CaptureFixture[str]) -> None:
    bag = write_bag(tmp_path / "run", known_run())
    lay = layout(split_path(bag, 0))
    cut(split_path(bag, 0), lay.chunks[-1][0] + 3)
    (bag / "metadata.yaml").unlink()
    assert cli.main([str(bag)]) == 0
    out = capsys.readouterr().out
    assert "recovered" in out and "run_0.mcap.damaged" in out
    assert "bytes dropped at the tail" in out and "metadata.yaml written" in out
    assert ODOM in out and STATUS in out
    assert cli.main([str(bag)]) == 0
    assert "complete" in capsys.readouterr().out


def test_cli_exit_codes_for_nothing_readable_and_bad_arguments(
        tmp_path: Path, cli: ModuleType, capsys: pytest.CaptureFixture[str]) -> None:
    empty = tmp_path / "crashed" / "crashed_0.mcap"
    empty.parent.mkdir()
    empty.write_bytes(b"")
    assert cli.main([str(empty.parent)]) == 1
    assert "nothing readable" in capsys.readouterr().err
    (tmp_path / "notes.txt").write_text("x")
    assert cli.main([str(tmp_path / "notes.txt")]) == 2
    assert "expected a bag folder or an .mcap file, found a file" in capsys.readouterr().err
    assert cli.main([str(tmp_path / "missing")]) == 2
    assert "no such bag folder or .mcap file" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        cli.main([])
    assert exit_info.value.code == 2


def test_a_single_mcap_file_is_rebuilt_without_metadata(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "run", known_run())
    loose = tmp_path / "loose.mcap"
    shutil.copyfile(split_path(bag, 0), loose)
    lay = layout(loose)
    cut(loose, lay.chunks[-1][0] + 3)
    report = recover_bag(loose)
    assert report.splits[0].status is SplitStatus.REBUILT and not report.metadata_written
    assert sorted(p.name for p in tmp_path.iterdir()) == ["loose.mcap", "loose.mcap.damaged",
                                                          "run"]
    by_mcap, summary = read_mcap(loose)
    assert summary.statistics.message_count == len(by_mcap) > 0
