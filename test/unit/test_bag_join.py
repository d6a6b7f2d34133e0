"""A run recorded where its data is produced, joined into one bag at the end.

A known run is written as a run writes it: the recorder's split (the virtual
leader at 10 Hz, :class:`qf_bag.writer.BagWriter`) and two parts, one of a
process hosting the plants (odometry of two quadcopters at 100 Hz) and one of a
process hosting the agents (their control at 100 Hz, from 0.3 s on), chunks of at
most 0.5 s (:class:`qf_bag.writer.PartWriter`). Every message has a stamp of its
own, so that time order is one order. The chunks of the three files overlap in
time. The folder is joined with :func:`qf_bag.join.join_bag` and the result read
with two independent readers: the ``mcap`` library's seeking reader
(``make_reader(...).iter_messages()``, in time order) and rosbags' ``AnyReader``
over the folder; both must give every message written, bytes identical, in time
order, and ``metadata.yaml`` must count them per topic. The compressed chunks of
the joined file must be those of the inputs, byte for byte.

Then what goes wrong: ids that clash (a bag of older writers, which all numbered
from 1), a second join, a join interrupted before and after its rename, a part
cut short by a crash at several offsets, a part still being written.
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
from mcap.reader import NonSeekingReader, make_reader
from mcap.writer import CompressionType
from mcap.writer import Writer as LibraryWriter
from rosbags.highlevel import AnyReader
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from qf_bag import join
from qf_bag.errors import BagInUseError
from qf_bag.join import InputKind, JoinStatus, join_bag, join_pending
from qf_bag.metadata import QOS_KEY, TYPE_HASH_KEY
from qf_bag.recovery import SplitStatus, recover_bag
from qf_bag.splits import PART_ID_FIRST, part_files, part_path, split_files, split_path
from qf_bag.typestore import qf_typestore
from qf_bag.writer import BagWriter, ChunkPolicy, PartWriter, TopicWriter

ROOT = Path(__file__).resolve().parents[2]
START_NS = 1_765_700_000_000_000_000  # run start [ns since epoch]
SECONDS = 3.0  # length of the known run [s]
FAST_HZ, SLOW_HZ = 100, 10
PERIOD_NS = 500_000_000  # chunk period of the test policy [ns]
CONTROL_FROM_NS = 300_000_000  # the agents' process starts later [ns]
QUADS = (1, 2)
ODOM = {q: f"/formation1/quad{q}/odom" for q in QUADS}
CONTROL = {q: f"/formation1/quad{q}/control" for q in QUADS}
LEADER = "/formation1/virtual_leader"
ODOM_TYPE, CONTROL_TYPE = "nav_msgs/msg/Odometry", "qf_interfaces/msg/ControlInput"
LEADER_TYPE = "geometry_msgs/msg/PoseStamped"
NEVER = QosTime(0, 0)
SENSOR_QOS = Qos(QosHistory.KEEP_LAST, 5, QosReliability.BEST_EFFORT, QosDurability.VOLATILE,
                 NEVER, NEVER, QosLiveliness.AUTOMATIC, NEVER, False)
STORE = qf_typestore()
PLANTS, AGENTS = "container_plants", "container_agents"


def policy() -> ChunkPolicy:
    return ChunkPolicy(period_ns=PERIOD_NS, sync=False)


@dataclass(frozen=True)
class Sent:
    """One message as written: topic, log time [ns], serialized bytes."""

    topic: str
    stamp_ns: int
    data: bytes


def _stamp(stamp_ns: int) -> Any:
    return STORE.types["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9,
                                                      nanosec=stamp_ns % 10**9)


def _odom(value: float, stamp_ns: int) -> bytes:
    t = STORE.types
    msg = t[ODOM_TYPE](
        header=t["std_msgs/msg/Header"](stamp=_stamp(stamp_ns), frame_id="world"),
        child_frame_id="quad1/base_link",
        pose=t["geometry_msgs/msg/PoseWithCovariance"](
            pose=t["geometry_msgs/msg/Pose"](
                position=t["geometry_msgs/msg/Point"](x=value, y=-value, z=10.0),
                orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)),
            covariance=np.zeros(36)),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](
            twist=t["geometry_msgs/msg/Twist"](
                linear=t["geometry_msgs/msg/Vector3"](x=1.0, y=0.0, z=0.0),
                angular=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)),
            covariance=np.zeros(36)))
    return bytes(STORE.serialize_cdr(msg, ODOM_TYPE))


def _control(value: float, stamp_ns: int) -> bytes:
    t = STORE.types
    msg = t[CONTROL_TYPE](header=t["std_msgs/msg/Header"](stamp=_stamp(stamp_ns),
                                                         frame_id="world"),
                          thrust=value, tau_yaw=0.0, tau_pitch=-value, tau_roll=0.5)
    return bytes(STORE.serialize_cdr(msg, CONTROL_TYPE))


def _leader(value: float, stamp_ns: int) -> bytes:
    t = STORE.types
    msg = t[LEADER_TYPE](
        header=t["std_msgs/msg/Header"](stamp=_stamp(stamp_ns), frame_id="world"),
        pose=t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=value, y=0.0, z=10.0),
            orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
    return bytes(STORE.serialize_cdr(msg, LEADER_TYPE))


@dataclass(frozen=True)
class Run:
    """The messages of the known run per writer, each list in write order."""

    recorder: list[Sent]
    plants: list[Sent]
    agents: list[Sent]

    @property
    def all(self) -> list[Sent]:
        return sorted(self.recorder + self.plants + self.agents, key=lambda s: s.stamp_ns)


def known_run(seconds: float = SECONDS, t0_ns: int = START_NS) -> Run:
    fast = [t0_ns + i * 10**9 // FAST_HZ for i in range(int(seconds * FAST_HZ))]
    plants = [Sent(ODOM[q], t + q, _odom(i + q / 10, t + q))
              for i, t in enumerate(fast) for q in QUADS]
    agents = [Sent(CONTROL[q], t + 2 + q, _control(i - q / 10, t + 2 + q))
              for i, t in enumerate(fast) if t - t0_ns >= CONTROL_FROM_NS for q in QUADS]
    recorder = [Sent(LEADER, t0_ns + i * 10**9 // SLOW_HZ + 5, _leader(float(i), 0))
                for i in range(int(seconds * SLOW_HZ))]
    return Run(recorder, plants, agents)


def fill(writer: TopicWriter, sent: list[Sent]) -> None:
    for s in sent:
        writer.write(s.topic, s.stamp_ns, s.data)


def write_part(bag: Path, name: str, sent: list[Sent]) -> Path:
    with PartWriter(bag, name, STORE, policy=policy()) as part:
        for topic in dict.fromkeys(s.topic for s in sent):
            msgtype = ODOM_TYPE if topic.endswith("odom") else CONTROL_TYPE
            part.add_topic(topic, msgtype, (SENSOR_QOS,))
        fill(part, sent)
    return part.file


def write_split(bag: Path, sent: list[Sent], append: bool = False) -> Path:
    with BagWriter(bag, STORE, append=append, policy=policy()) as split:
        split.add_topic(LEADER, LEADER_TYPE)
        fill(split, sent)
    return split.split


def write_run(bag: Path, run: Run) -> None:
    write_split(bag, run.recorder)
    write_part(bag, PLANTS, run.plants)
    write_part(bag, AGENTS, run.agents)


def read_mcap(file: Path) -> list[Sent]:
    """Every message of one file, by the mcap library's seeking reader (time order)."""
    with file.open("rb") as stream:
        return [Sent(channel.topic, message.log_time, bytes(message.data))
                for _, channel, message in make_reader(stream).iter_messages()]


def read_walking(file: Path) -> list[Sent]:
    """Every message of one file, by a reader that walks it front to back."""
    with file.open("rb") as stream:
        return [Sent(channel.topic, message.log_time, bytes(message.data))
                for _, channel, message in NonSeekingReader(stream).iter_messages(
                    log_time_order=False)]


def read_rosbags(bag: Path) -> list[Sent]:
    """The bag folder as rosbags' AnyReader reads it."""
    with AnyReader([bag]) as reader:
        return [Sent(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


def meta(bag: Path) -> dict[str, Any]:
    info: dict[str, Any] = yaml.safe_load(
        (bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return info


def counts_in_metadata(bag: Path) -> dict[str, int]:
    out: dict[str, int] = {}
    for entry in meta(bag)["topics_with_message_count"]:
        name = entry["topic_metadata"]["name"]
        out[name] = out.get(name, 0) + entry["message_count"]
    return out


def per_topic(sent: list[Sent]) -> dict[str, int]:
    out: dict[str, int] = {}
    for s in sent:
        out[s.topic] = out.get(s.topic, 0) + 1
    return out


def summary_of(file: Path) -> Any:
    with file.open("rb") as stream:
        return make_reader(stream).get_summary()


def compressed_chunks(file: Path) -> list[bytes]:
    """The Chunk records of ``file`` (compressed records included), in file order."""
    data = file.read_bytes()
    return [data[c.chunk_start_offset:c.chunk_start_offset + c.chunk_length]
            for c in sorted(summary_of(file).chunk_indexes, key=lambda c: c.chunk_start_offset)]


def check_one_bag(bag: Path, expected: list[Sent]) -> None:
    """The folder is one split and metadata.yaml; both readers give ``expected`` in
    time order, and metadata.yaml counts it."""
    output = split_path(bag, 0)
    assert split_files(bag) == [output] and not part_files(bag)
    by_mcap = read_mcap(output)
    assert by_mcap == expected
    assert read_rosbags(bag) == expected
    assert sorted(read_walking(output), key=lambda s: s.stamp_ns) == expected
    info = meta(bag)
    assert info["relative_file_paths"] == [output.name]
    assert info["message_count"] == info["files"][0]["message_count"] == len(expected)
    assert info["starting_time"]["nanoseconds_since_epoch"] == expected[0].stamp_ns
    assert info["duration"]["nanoseconds"] == expected[-1].stamp_ns - expected[0].stamp_ns
    assert counts_in_metadata(bag) == per_topic(expected)


# --------------------------------------------------------------------------
# The round trip
# --------------------------------------------------------------------------

def test_a_split_and_two_parts_join_into_one_bag_read_in_time_order_by_both_readers(
        tmp_path: Path) -> None:
    run = known_run()
    bag = tmp_path / "run"
    write_run(bag, run)
    inputs = [split_path(bag, 0), *part_files(bag)]
    chunks_before = sorted(c for f in inputs for c in compressed_chunks(f))

    report = join_bag(bag)

    assert report.status is JoinStatus.JOINED and report.readable
    assert [(i.kind, i.message_count) for i in report.inputs] == [
        (InputKind.SPLIT, len(run.recorder)), (InputKind.PART, len(run.agents)),
        (InputKind.PART, len(run.plants))]
    assert report.renumbered == () and report.chunks_rewritten == 0
    assert report.chunks_copied == len(chunks_before)
    assert report.message_counts == per_topic(run.all)
    assert (report.start_ns, report.end_ns) == (run.all[0].stamp_ns, run.all[-1].stamp_ns)
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run_0.mcap"]
    check_one_bag(bag, run.all)
    # nothing decoded or re-encoded: the compressed chunks are the inputs'
    assert sorted(compressed_chunks(split_path(bag, 0))) == chunks_before


def test_the_joined_chunks_overlap_in_time_and_are_ordered_by_their_start(
        tmp_path: Path) -> None:
    bag = tmp_path / "run"
    write_run(bag, known_run())
    join_bag(bag)
    chunks = sorted(summary_of(split_path(bag, 0)).chunk_indexes,
                    key=lambda c: c.chunk_start_offset)
    starts = [c.message_start_time for c in chunks]
    assert starts == sorted(starts)
    assert any(b.message_start_time < a.message_end_time for a, b in zip(chunks, chunks[1:]))


def test_the_joined_bag_keeps_every_topics_type_qos_and_hash(tmp_path: Path) -> None:
    bag = tmp_path / "run"
    write_run(bag, known_run())
    join_bag(bag)
    entries = {e["topic_metadata"]["name"]: e["topic_metadata"]
               for e in meta(bag)["topics_with_message_count"]}
    assert entries[ODOM[1]]["type"] == ODOM_TYPE
    assert entries[CONTROL[2]]["type"] == CONTROL_TYPE
    assert entries[LEADER]["offered_qos_profiles"] == []
    assert entries[ODOM[1]]["offered_qos_profiles"][0]["reliability"] == "best_effort"
    assert entries[CONTROL[1]]["type_description_hash"] == STORE.hash_rihs01(CONTROL_TYPE)
    summary = summary_of(split_path(bag, 0))
    channel = next(c for c in summary.channels.values() if c.topic == CONTROL[1])
    assert set(channel.metadata) == {QOS_KEY, TYPE_HASH_KEY}
    with AnyReader([bag]) as reader:
        odom = next(c for c in reader.connections if c.topic == ODOM[1])
        assert odom.ext.offered_qos_profiles == [SENSOR_QOS]
        control = next(c for c in reader.connections if c.topic == CONTROL[1])
        assert "float64 tau_pitch" in control.msgdef.data
        raw = next(r for c, _, r in reader.messages([control]))
        assert reader.deserialize(raw, CONTROL_TYPE).tau_roll == 0.5


def test_every_writer_of_a_run_numbers_with_ids_of_its_own(tmp_path: Path) -> None:
    bag = tmp_path / "run"
    write_run(bag, known_run())
    write_part(bag, PLANTS, known_run(0.2).plants)  # the plants' process restarted
    files = [split_path(bag, 0), *part_files(bag)]
    assert [f.name for f in files] == ["run_0.mcap", f"{AGENTS}_0.mcap", f"{PLANTS}_0.mcap",
                                       f"{PLANTS}_1.mcap"]
    ids = []
    for file in files:
        summary = summary_of(file)
        ids.append(set(summary.channels) | set(summary.schemas))
    assert all(i < PART_ID_FIRST for i in ids[0])
    assert all(i >= PART_ID_FIRST for part in ids[1:] for i in part)
    assert all(a.isdisjoint(b) for k, a in enumerate(ids) for b in ids[k + 1:])


def test_a_restarted_recorder_and_part_join_with_the_rest(tmp_path: Path) -> None:
    first, second = known_run(1.5), known_run(1.0, t0_ns=START_NS + 2 * 10**9)
    bag = tmp_path / "run"
    write_run(bag, first)
    write_split(bag, second.recorder, append=True)
    write_part(bag, PLANTS, second.plants)
    write_part(bag, AGENTS, second.agents)
    report = join_bag(bag)
    assert report.status is JoinStatus.JOINED and len(report.inputs) == 6
    assert report.renumbered == ()
    check_one_bag(bag, first.all + second.all)


# --------------------------------------------------------------------------
# While the run goes on
# --------------------------------------------------------------------------

def test_parts_started_before_the_recorder_are_no_splits_to_todays_readers(
        tmp_path: Path) -> None:
    run = known_run(1.0)
    bag = tmp_path / "run"
    part = PartWriter(bag, PLANTS, STORE, policy=policy())  # before the recorder
    try:
        part.add_topic(ODOM[1], ODOM_TYPE)
        fill(part, [s for s in run.plants if s.topic == ODOM[1]])
        recorder = write_split(bag, run.recorder)  # its close writes metadata.yaml
        assert split_files(bag) == [recorder]
        assert meta(bag)["relative_file_paths"] == ["run_0.mcap"]
        assert read_rosbags(bag) == run.recorder
        assert recover_bag(bag).complete
        assert join_pending(bag)
        with pytest.raises(BagInUseError, match=f"part {PLANTS}_0.mcap is being written"):
            join_bag(bag)
    finally:
        part.close()
    assert join_bag(bag).status is JoinStatus.JOINED
    expected = sorted(run.recorder + [s for s in run.plants if s.topic == ODOM[1]],
                      key=lambda s: s.stamp_ns)
    check_one_bag(bag, expected)


def test_a_part_syncs_in_the_background_by_default_and_is_complete_on_close(
        tmp_path: Path) -> None:
    run = known_run(1.0)
    bag = tmp_path / "run"
    with PartWriter(bag, PLANTS, STORE) as part:
        assert part.policy.background_sync and part.policy.sync
        part.add_topic(ODOM[1], ODOM_TYPE)
        fill(part, [s for s in run.plants if s.topic == ODOM[1]])
    assert read_mcap(part.file) == [s for s in run.plants if s.topic == ODOM[1]]


def test_a_part_name_must_be_a_plain_file_name(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="part name: expected .* found 'a/b'"):
        PartWriter(tmp_path / "run", "a/b", STORE)
    assert not (tmp_path / "run").exists()


# --------------------------------------------------------------------------
# Ids that clash
# --------------------------------------------------------------------------

def _old_split(file: Path, sent: list[Sent], msgtype: str) -> None:
    """A split as older code wrote it: the mcap library's writer, ids from 1, schemas
    and channels inside the chunks."""
    with file.open("wb") as stream:
        writer = LibraryWriter(stream, chunk_size=4096, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="older qf_bag")
        msgdef, _ = STORE.generate_msgdef(msgtype, ros_version=2)
        schema = writer.register_schema(msgtype, "ros2msg", msgdef.encode())
        channels = {}
        for topic in dict.fromkeys(s.topic for s in sent):
            channels[topic] = writer.register_channel(
                topic, "cdr", schema,
                {QOS_KEY: "[]", TYPE_HASH_KEY: STORE.hash_rihs01(msgtype)})
        for s in sent:
            writer.add_message(channels[s.topic], s.stamp_ns, s.data, s.stamp_ns)
        writer.finish()


def test_clashing_ids_of_an_older_bag_are_renumbered_inside_the_chunks(
        tmp_path: Path) -> None:
    run = known_run(1.0)
    bag = tmp_path / "run"
    bag.mkdir()
    _old_split(split_path(bag, 0), run.recorder, LEADER_TYPE)
    _old_split(split_path(bag, 1), run.agents, CONTROL_TYPE)  # ids 1, 2, 3 again
    write_part(bag, PLANTS, run.plants)
    assert set(summary_of(split_path(bag, 0)).channels) <= set(
        summary_of(split_path(bag, 1)).channels)

    report = join_bag(bag)

    assert report.status is JoinStatus.JOINED
    assert [p.name for p in report.renumbered] == ["split-run_1.mcap"]
    renumbered = next(i for i in report.inputs if i.renumbered)
    assert report.chunks_rewritten == renumbered.chunks > 1
    check_one_bag(bag, run.all)  # also walked front to back: the records inside the
    # rewritten chunks (channels, schemas, messages) agree with the summary


def test_identical_channels_of_two_older_splits_stay_one_channel(tmp_path: Path) -> None:
    first, second = known_run(1.0), known_run(1.0, t0_ns=START_NS + 2 * 10**9)
    bag = tmp_path / "run"
    bag.mkdir()
    _old_split(split_path(bag, 0), first.agents, CONTROL_TYPE)
    _old_split(split_path(bag, 1), second.agents, CONTROL_TYPE)  # the same ids, same topics
    write_part(bag, PLANTS, first.plants)
    report = join_bag(bag)
    assert report.renumbered == () and report.chunks_rewritten == 0
    assert len(summary_of(split_path(bag, 0)).channels) == len(QUADS) * 2
    check_one_bag(bag, sorted(first.agents + second.agents + first.plants,
                              key=lambda s: s.stamp_ns))


# --------------------------------------------------------------------------
# Again, and interrupted
# --------------------------------------------------------------------------

def _snapshot(bag: Path) -> dict[str, tuple[bytes, int]]:
    return {str(p.relative_to(bag)): (p.read_bytes(), p.stat().st_mtime_ns)
            for p in sorted(bag.rglob("*")) if p.is_file()}


def test_a_joined_bag_is_left_untouched_by_a_second_join(tmp_path: Path) -> None:
    bag = tmp_path / "run"
    write_run(bag, known_run())
    join_bag(bag)
    before = _snapshot(bag)
    report = join_bag(bag)
    assert report.status is JoinStatus.SINGLE and report.complete
    assert report.message_counts == per_topic(known_run().all)
    assert _snapshot(bag) == before
    assert not join_pending(bag)


class Crash(Exception):
    """Stands for the process being killed at that point."""


def _crash(*_args: object, **_kwargs: object) -> Any:
    raise Crash


def test_a_join_cut_before_its_rename_is_run_again_from_the_inputs(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    first, second = known_run(1.5), known_run(1.0, t0_ns=START_NS + 2 * 10**9)
    bag = tmp_path / "run"
    write_run(bag, first)
    write_split(bag, second.recorder, append=True)
    recorder_split_0 = split_path(bag, 0).read_bytes()
    with monkeypatch.context() as patch:
        patch.setattr(join, "_copy", _crash)
        with pytest.raises(Crash):
            join_bag(bag)
    # the inputs are all there; split 1 waits in parts/, where no rosbag2 reader looks
    assert split_path(bag, 0).read_bytes() == recorder_split_0
    assert [p.name for p in part_files(bag)] == [f"{AGENTS}_0.mcap", f"{PLANTS}_0.mcap",
                                                 "split-run_1.mcap"]
    # what a kill -9 leaves of the joined file
    (bag / "run_0.mcap.joining").write_bytes(b"\x89MCAP0\r\n" + b"\0" * 1000)

    report = join_bag(bag)

    assert report.status is JoinStatus.JOINED
    assert not (bag / "run_0.mcap.joining").exists()
    check_one_bag(bag, sorted(first.all + second.recorder, key=lambda s: s.stamp_ns))


def test_a_join_cut_after_its_rename_removes_the_inputs_it_left(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    run = known_run()
    bag = tmp_path / "run"
    write_run(bag, run)
    with monkeypatch.context() as patch:
        patch.setattr(join, "_remove", _crash)
        with pytest.raises(Crash):
            join_bag(bag)
    # the joined file and metadata.yaml are in place; the parts are still there
    assert len(part_files(bag)) == 2
    assert read_rosbags(bag) == run.all  # no message twice meanwhile
    assert recover_bag(bag).complete

    report = join_bag(bag)

    assert report.status is JoinStatus.RESUMED
    assert sorted(p.name for p in report.removed) == [f"{AGENTS}_0.mcap", f"{PLANTS}_0.mcap"]
    check_one_bag(bag, run.all)
    assert not (bag / "parts").exists()


# --------------------------------------------------------------------------
# A part cut short
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class Layout:
    """Where the records of a complete file lie, from the mcap library's index."""

    header_end: int
    chunks: list[tuple[int, int, int, int]]  # (start, end, end of its indexes, last stamp)
    summary_start: int


def layout(file: Path) -> Layout:
    data = file.read_bytes()
    _, header_length = struct.unpack_from("<BQ", data, 8)
    chunks = sorted((c.chunk_start_offset, c.chunk_start_offset + c.chunk_length,
                     c.chunk_start_offset + c.chunk_length + c.message_index_length,
                     c.message_end_time) for c in summary_of(file).chunk_indexes)
    (summary_start,) = struct.unpack_from("<Q", data, len(data) - 8 - 20)
    return Layout(8 + 9 + header_length, chunks, summary_start)


def _cut_points(lay: Layout) -> dict[str, tuple[int, int]]:
    """Cut offset, and the last stamp that must survive it, per kind of cut."""
    mid = len(lay.chunks) // 2
    start, end, indexed, last = lay.chunks[mid]
    before = lay.chunks[mid - 1][3]
    return {
        "mid-chunk": ((start + end) // 2, before),
        "inside a record header": (start + 4, before),
        "inside a message index": (end + 12, last),
        "at a record boundary": (indexed, last),
        "in the summary": (lay.summary_start + 10, lay.chunks[-1][3]),
        "right after the header": (lay.header_end, 0),
    }


@pytest.mark.parametrize("where", ["mid-chunk", "inside a record header",
                                   "inside a message index", "at a record boundary",
                                   "in the summary", "right after the header"])
def test_a_part_cut_short_is_recovered_and_joined(tmp_path: Path, where: str) -> None:
    run = known_run()
    bag = tmp_path / "run"
    write_run(bag, run)
    file = part_path(bag, PLANTS, 0)
    at, survives_ns = _cut_points(layout(file))[where]
    file.write_bytes(file.read_bytes()[:at])

    report = join_bag(bag)

    (found,) = [r for r in report.recovery if r.file == file]
    joined = read_mcap(split_path(bag, 0))
    kept = [s for s in joined if s.topic in ODOM.values()]
    if where == "right after the header":
        assert found.status is SplitStatus.UNREADABLE and found.kept_as is not None
        assert found.kept_as.name == f"{PLANTS}_0.mcap.damaged"
        assert kept == []
    else:
        assert found.status is SplitStatus.REBUILT
        assert kept == run.plants[:len(kept)]  # the first n written, nothing else
        assert all(s in kept for s in run.plants if s.stamp_ns <= survives_ns)
    assert report.status is JoinStatus.JOINED
    expected = sorted(run.recorder + run.agents + kept, key=lambda s: s.stamp_ns)
    check_one_bag(bag, expected)
    assert report.message_counts == per_topic(expected)


@pytest.mark.parametrize("background", [False, True])
def test_a_killed_part_loses_at_most_its_last_chunk(tmp_path: Path, background: bool) -> None:
    run = known_run()
    bag = tmp_path / "run"
    write_split(bag, run.recorder)
    write_part(bag, AGENTS, run.agents)
    synced = ChunkPolicy(period_ns=PERIOD_NS, sync=True, background_sync=background)
    part = PartWriter(bag, PLANTS, STORE, policy=synced)
    try:
        for topic in ODOM.values():
            part.add_topic(topic, ODOM_TYPE)
        fill(part, run.plants)
        # what a kill -9 leaves: the bytes the kernel has, no summary
        crashed = tmp_path / "crashed"
        shutil.copytree(bag, crashed, ignore=shutil.ignore_patterns(part.file.name))
        shutil.copyfile(part.file, part_path(crashed, PLANTS, 0))
    finally:
        part.close()
    report = join_bag(crashed)
    assert report.status is JoinStatus.JOINED
    kept = [s for s in read_rosbags(crashed) if s.topic in ODOM.values()]
    assert kept == run.plants[:len(kept)]
    assert run.plants[-1].stamp_ns - kept[-1].stamp_ns <= PERIOD_NS + 10**9 // FAST_HZ
    check_one_bag(crashed, sorted(run.recorder + run.agents + kept, key=lambda s: s.stamp_ns))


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


def test_cli_repairs_a_cut_part_then_joins(
        tmp_path: Path, cli: ModuleType, capsys: pytest.CaptureFixture[str]) -> None:
    run = known_run()
    bag = tmp_path / "run"
    write_run(bag, run)
    file = part_path(bag, PLANTS, 0)
    lay = layout(file)
    file.write_bytes(file.read_bytes()[:lay.chunks[-1][0] + 3])
    assert cli.main([str(bag)]) == 0
    out = capsys.readouterr().out
    assert f"{PLANTS}_0.mcap: rebuilt" in out and f"{PLANTS}_0.mcap.damaged" in out
    assert "joined 3 inputs into run_0.mcap" in out and "metadata.yaml written" in out
    assert ODOM[1] in out and CONTROL[2] in out
    assert cli.main([str(bag)]) == 0
    assert "complete" in capsys.readouterr().out
    assert sorted(p.name for p in (bag / "parts").iterdir()) == [f"{PLANTS}_0.mcap.damaged"]


def test_cli_refuses_a_bag_whose_part_is_being_written(
        tmp_path: Path, cli: ModuleType, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "run"
    write_split(bag, known_run(0.5).recorder)
    with PartWriter(bag, PLANTS, STORE, policy=policy()):
        assert cli.main([str(bag)]) == 2
    assert "is being written by a running process" in capsys.readouterr().err
