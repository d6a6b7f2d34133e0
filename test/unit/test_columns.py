"""qf_bag.columns: fields decoded column-wise agree with rosbags' message-by-message decoding.

A bag with every qf message type (nested messages in the relays, sequences in the
heartbeats, empty and not) is read twice: once by :func:`read_columns`, once by
:func:`qf_bag.reader.read_messages` (rosbags ``deserialize``); every field of every
message must be equal. Batches are made small so a topic spans several.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from synthetic_runs import MISSION_TEXT, SyntheticBag, build_plan_run

from qf_bag import columns
from qf_bag.columns import decode_batch, read_columns
from qf_bag.errors import BagError, BagTypeError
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


def test_big_endian_or_truncated_messages_are_refused() -> None:
    store = qf_typestore()
    point = store.types["geometry_msgs/msg/Point"](x=1.0, y=2.0, z=3.0)
    raw = bytes(store.serialize_cdr(point, "geometry_msgs/msg/Point"))
    assert decode_batch(store, "geometry_msgs/msg/Point", [raw], ["z"])["z"].tolist() == [3.0]
    big_endian = raw[:1] + b"\x00" + raw[2:]
    with pytest.raises(BagError, match="little-endian"):
        decode_batch(store, "geometry_msgs/msg/Point", [big_endian], ["z"])
    with pytest.raises(BagError, match="truncated"):
        decode_batch(store, "geometry_msgs/msg/Point", [raw[:-4]], ["z"])


def test_a_topic_without_messages_gives_empty_columns() -> None:
    store = qf_typestore()
    out = decode_batch(store, "qf_interfaces/msg/GroundStationStatus", [],
                       ["covering", "note", "mission_time"])
    assert [len(c) for c in out.values()] == [0, 0, 0]
