"""qf_bag.columns: fields decoded column-wise agree with rosbags' message-by-message decoding.

A bag with every qf message type (nested messages in the relays, sequences in the
heartbeats, empty and not) is read twice: once by :func:`read_columns`, once by
:func:`qf_bag.reader.read_messages` (rosbags ``deserialize``); every field of every
message must be equal. Batches are made small so a topic spans several.

Malformed messages (cut, flipped bytes, wrong lengths, random bodies) are decoded
exactly when rosbags can deserialize them, to the same values; in a bag they are
skipped and counted, and the rest of every topic reads as if they were not there.
"""

from __future__ import annotations

import random
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from malformed_bags import with_malformed
from rosbags.highlevel import AnyReader
from rosbags.serde import SerdeError
from synthetic_runs import MISSION_TEXT, SyntheticBag, build_plan_run

from qf_bag import columns
from qf_bag.columns import decode_batch, read_columns
from qf_bag.errors import BagTypeError
from qf_bag.mcap_scan import ScanError
from qf_bag.reader import read_messages
from qf_bag.typestore import qf_typestore

EVERY_FIELD = {
    "nav_msgs/msg/Odometry": ("header.stamp.sec", "header.stamp.nanosec", "header.frame_id",
                              "child_frame_id", "pose.pose.position.x", "pose.pose.position.z",
                              "pose.pose.orientation.w", "pose.covariance",
                              "twist.twist.angular.z", "twist.covariance"),
    "qf_interfaces/msg/ControlInput": ("header.stamp.sec", "header.frame_id", "thrust", "tau_yaw",
                                       "tau_pitch", "tau_roll"),
    "qf_interfaces/msg/AgentStatus": ("header.stamp.nanosec", "agent", "formation", "scheme",
                                      "command_source", "mode", "station", "phase", "command_age",
                                      "commanded_position.x", "reference.y", "position.z", "yaw",
                                      "tracking_error.x", "formation_error.z", "control_effort",
                                      "nearest_neighbour", "nearest_neighbour_distance"),
    "qf_interfaces/msg/VirtualLeaderCommand": ("header.stamp.sec", "formation", "station", "seq",
                                               "phase", "mission_time", "position.x", "yaw"),
    "qf_interfaces/msg/GroundStationStatus": ("header.frame_id", "station", "formation",
                                              "covering", "covering_mission_time",
                                              "covering_altitude", "phase", "mission_time",
                                              "commanded_altitude", "altitude_hold", "note"),
    "qf_interfaces/msg/CommandRelay": ("relayed_by", "relayer_position.y", "command.station",
                                       "command.seq", "command.mission_time", "command.yaw"),
    "geometry_msgs/msg/PoseStamped": ("header.frame_id", "pose.position.z",
                                      "pose.orientation.w"),
}
"""Fields read from each type: strings, numbers, nested messages, arrays, sequences."""


def _field(message: Any, path: str) -> Any:
    for name in path.split("."):
        message = getattr(message, name)
    return message


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("columns")
    mission_file = root / "synthetic.yaml"
    mission_file.write_text(MISSION_TEXT)
    return build_plan_run(root / "run", mission_file, relay_hz=2.0)


def test_every_field_agrees_with_rosbags(bag: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(columns, "BATCH", 100)  # topics of several batches
    read = read_columns(bag, lambda _topic, msgtype: EVERY_FIELD.get(msgtype, ()))
    assert {c.msgtype for c in read.columns.values()} == set(EVERY_FIELD)
    seen = dict.fromkeys(read.columns, 0)
    for item in read_messages(bag, list(read.columns)):
        topic = read.columns[item.topic]
        k = seen[item.topic]
        assert topic.timestamp_ns[k] == item.timestamp_ns
        for path, column in topic.fields.items():
            expected = _field(item.message, path)
            if isinstance(expected, str):
                assert column[k] == expected, (item.topic, path, k)
            else:
                np.testing.assert_array_equal(np.asarray(column[k]), np.asarray(expected),
                                              err_msg=f"{item.topic} {path} #{k}")
        seen[item.topic] = k + 1
    assert seen == {t: len(c) for t, c in read.columns.items()}
    assert read.topics == {t: (c.msgtype, len(c)) for t, c in read.columns.items()}


def test_empty_sequences_and_strings_keep_the_fields_after_them_aligned(tmp_path: Path) -> None:
    b = SyntheticBag()
    b.heartbeat(1, 0.0, covering=[], phase="", mission_time=1.5, altitude=3.0, note="")
    b.heartbeat(1, 0.1, covering=[1, 2], phase="track", mission_time=2.5, altitude=4.0, note="x")
    read = read_columns(b.write(tmp_path / "bag"), lambda _t, _m: (
        "covering", "covering_mission_time", "phase", "mission_time", "altitude_hold", "note"))
    f = read.columns["/formation1/ground_station/status"].fields
    assert [c.tolist() for c in f["covering"]] == [[], [1, 2]]
    assert [c.tolist() for c in f["covering_mission_time"]] == [[], [2.5, 2.5]]
    assert f["phase"].tolist() == ["", "track"] and f["note"].tolist() == ["", "x"]
    assert f["mission_time"].tolist() == [1.5, 2.5]
    assert f["altitude_hold"].dtype == np.bool_ and not f["altitude_hold"].any()


def test_a_field_not_in_the_type_is_refused_with_its_name(bag: Path) -> None:
    with pytest.raises(BagTypeError, match="has no field pose.nope"):
        read_columns(bag, lambda _t, msgtype: ("pose.nope",)
                     if msgtype == "geometry_msgs/msg/PoseStamped" else ())


def test_big_endian_truncated_or_padded_messages_are_skipped_with_the_reason() -> None:
    store = qf_typestore()
    point = store.types["geometry_msgs/msg/Point"](x=1.0, y=2.0, z=3.0)
    raw = bytes(store.serialize_cdr(point, "geometry_msgs/msg/Point"))
    big_endian = raw[:1] + b"\x00" + raw[2:]
    batch = decode_batch(store, "geometry_msgs/msg/Point",
                         [raw, big_endian, raw[:-4], raw + bytes(4), b"\x00", raw], ["z"])
    assert batch.decoded.tolist() == [True, False, False, False, False, True]
    assert batch.fields["z"].tolist() == [3.0, 3.0]
    for reason, expected in zip(batch.reasons, ["little-endian", "z: the message ends inside",
                                                "bytes after the last field", "CDR header"]):
        assert expected in reason


def test_a_topic_without_messages_gives_empty_columns() -> None:
    store = qf_typestore()
    out = decode_batch(store, "qf_interfaces/msg/GroundStationStatus", [],
                       ["covering", "note", "mission_time"])
    assert [len(c) for c in out.fields.values()] == [0, 0, 0] and not out.reasons


def _mutations(raw: bytes, rng: random.Random) -> list[bytes]:
    """Damaged copies of ``raw`` (its CDR header kept): cuts, flipped bytes, random
    lengths written over aligned words, random bodies."""
    out = [raw[:n] for n in range(4, len(raw), max(1, len(raw) // 40))]
    for _ in range(60):
        flipped = bytearray(raw)
        for _ in range(rng.randrange(1, 4)):
            flipped[rng.randrange(4, len(raw))] = rng.randrange(256)
        out.append(bytes(flipped))
        word = bytearray(raw)
        at = 4 + 4 * rng.randrange((len(raw) - 8) // 4)
        value = rng.choice([0, 1, 2, 3, 7, 100, 2**31, 2**32 - 1, rng.randrange(2**32)])
        struct.pack_into("<I", word, at, value)
        out.append(bytes(word))
        out.append(raw[:4] + rng.randbytes(rng.randrange(len(raw))))
    return out


def test_a_message_is_decoded_exactly_when_rosbags_can_deserialize_it(bag: Path) -> None:
    store = qf_typestore()
    rng = random.Random(7)
    samples: dict[str, list[bytes]] = {}
    with AnyReader([bag]) as reader:
        for connection, _, raw in reader.messages():
            if connection.msgtype in EVERY_FIELD and len(samples.get(connection.msgtype, [])) < 3:
                samples.setdefault(connection.msgtype, []).append(bytes(raw))
    assert set(samples) == set(EVERY_FIELD)
    for msgtype, good in samples.items():
        messages = [m for raw in good for m in _mutations(raw, rng)] + good
        batch = decode_batch(store, msgtype, messages, EVERY_FIELD[msgtype])
        decoded = []
        for raw in messages:
            try:
                decoded.append(store.deserialize_cdr(raw, msgtype))
            except SerdeError:
                decoded.append(None)
        assert batch.decoded.tolist() == [m is not None for m in decoded], msgtype
        assert 0 < batch.decoded.sum() < len(messages)  # both kinds were tried
        kept = [m for m in decoded if m is not None]
        for path, column in batch.fields.items():
            for k, message in enumerate(kept):
                np.testing.assert_array_equal(np.asarray(column[k]),
                                              np.asarray(_field(message, path)),
                                              err_msg=f"{msgtype} {path} #{k}")


@pytest.fixture(scope="module")
def malformed(bag: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, int]]:
    """A copy of ``bag`` with malformed messages on six topics, and how many on each."""
    topics = ["/formation1/quad1/odom", "/formation1/quad1/control", "/formation1/quad2/uplink",
              "/formation2/quad5/status", "/formation1/ground_station/status",
              "/formation1/quad3/relay"]
    out = tmp_path_factory.mktemp("malformed") / "bag"
    return out, with_malformed(bag, out, topics)


@pytest.mark.parametrize("reader", ["scan", "rosbags"])
def test_malformed_messages_are_skipped_counted_and_the_rest_read(
        bag: Path, malformed: tuple[Path, dict[str, int]], monkeypatch: pytest.MonkeyPatch,
        reader: str) -> None:
    path, added = malformed
    if reader == "rosbags":
        monkeypatch.setattr(columns, "_scan", lambda _path, _batches: (None, ()))
    monkeypatch.setattr(columns, "BATCH", 100)  # a malformed message in many batches
    select = lambda _topic, msgtype: EVERY_FIELD.get(msgtype, ())  # noqa: E731
    clean, read = read_columns(bag, select), read_columns(path, select)
    assert read.skipped.counts == added
    assert all(": " in why for _, why in read.skipped.first.values())
    assert read.topics == {t: (kind, n + added.get(t, 0)) for t, (kind, n) in clean.topics.items()}
    for topic, expected in clean.columns.items():
        got = read.columns[topic]
        assert got.timestamp_ns.tolist() == expected.timestamp_ns.tolist(), topic
        for path, column in expected.fields.items():
            if column.dtype == object and len(column) and isinstance(column[0], np.ndarray):
                column, value = np.concatenate(column), np.concatenate(got.fields[path])
            else:
                value = got.fields[path]
            np.testing.assert_array_equal(value, column, err_msg=f"{topic} {path}")


def test_a_damaged_file_is_named_not_counted_as_malformed_messages(
        bag: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(files: list[Path], _topics: object) -> object:
        raise ScanError(f"{files[0]}: chunk at byte 1234 fails its CRC")

    monkeypatch.setattr(columns, "scan_messages", refuse)
    read = read_columns(bag, lambda _t, msgtype: EVERY_FIELD.get(msgtype, ()))
    assert len(read.file_notes) == 1 and "fails its CRC; read with rosbags" in read.file_notes[0]
    assert not read.skipped and sum(len(c) for c in read.columns.values()) > 0
