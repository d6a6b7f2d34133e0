"""``analyze_bag.py RUN --export csv|parquet DIR``: one flat table per topic.

A synthetic bag (:mod:`synthetic_runs`) holds odometry, control, status, a
virtual leader, station heartbeats whose sequences change length, and ``/tf``
with two transforms a message; a copy has malformed messages added
(:mod:`malformed_bags`). The tables are read back with pyarrow and compared with
what was written, value by value.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq
import pytest
from malformed_bags import with_malformed
from synthetic_runs import BAG_START_NS, SyntheticBag, tool

from qf_analysis.export import ExportFormat, FlatLayout, flat_paths, table_name
from qf_bag.typestore import qf_typestore

ODOM, CONTROL, STATUS = "/formation1/quad1/odom", "/formation1/quad1/control", \
    "/formation1/quad1/status"
STATION, LEADER, TF = "/formation1/ground_station/status", "/formation1/virtual_leader", "/tf"
SESSION = 2**64 - 5
"""The stations' session id in the synthetic run (uint64)."""
STEPS = 40
"""Messages per topic of the synthetic run (10 Hz, 4 s)."""


@dataclass(frozen=True)
class Bags:
    clean: Path
    malformed: Path
    added: dict[str, int]


def _tf(bag: SyntheticBag, t: float) -> None:
    T = bag.types
    transforms = [T["geometry_msgs/msg/TransformStamped"](
        header=bag.header(t), child_frame_id=f"formation1/quad{i}/base_link",
        transform=T["geometry_msgs/msg/Transform"](
            translation=bag.vector((t, float(i), 10.0)),
            rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
        for i in (1, 2)]
    bag.add(TF, "tf2_msgs/msg/TFMessage", t, T["tf2_msgs/msg/TFMessage"](transforms=transforms))


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> Bags:
    root = tmp_path_factory.mktemp("export")
    b = SyntheticBag()
    for k in range(STEPS):
        t = k * 0.1
        b.odom(1, 1, t, (t, 2.0 * t, 10.0))
        b.control(1, 1, t, (1.0 + t, 0.1, 0.2, 0.3))
        b.status(1, 1, t, scheme="servo", source="ground_station", mode="tracking",
                 station="formation1/ground_station", phase="track", command_age=0.05,
                 commanded=(t, 0.0, 10.0), position=(t, 0.1, 10.0))
        b.leader(1, t, (t, 0.0, 10.0))
        b.heartbeat(1, t, covering=[1] if k < STEPS // 2 else [1, 2], phase="track",
                    mission_time=t, altitude=10.0)
        b.items[-1][3].session = SESSION  # a random 64-bit id: past int64
        _tf(b, t)
    clean = b.write(root / "clean")
    added = with_malformed(clean, root / "malformed", [ODOM, CONTROL, STATUS])
    return Bags(clean, root / "malformed", added)


def _read(path: Path) -> pa.Table:
    if path.suffix == ".parquet":
        return pq.read_table(path)
    # a reader infers a double from an integer past int64; the file holds its digits
    return pa_csv.read_csv(path, convert_options=pa_csv.ConvertOptions(
        column_types={"session": pa.uint64()}))


def _assert_same_table(got: pa.Table, expected: pa.Table) -> None:
    """Same columns, same values (NaN equal to NaN, as the status's no-neighbour distance)."""
    assert got.column_names == expected.column_names
    for name in expected.column_names:
        np.testing.assert_array_equal(got[name].to_numpy(zero_copy_only=False),
                                      expected[name].to_numpy(zero_copy_only=False), err_msg=name)


def _export(bag: Path, fmt: str, out: Path) -> int:
    return int(tool("analyze_bag").main([str(bag), "--export", fmt, str(out)]))


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_every_topic_becomes_one_table_of_its_messages_stamped_and_flattened(
        bags: Bags, fmt: str, tmp_path: Path) -> None:
    assert _export(bags.clean, fmt, tmp_path / "out") == 0
    manifest = json.loads((tmp_path / "out" / "export.json").read_text())
    assert {t["topic"] for t in manifest["tables"]} == {ODOM, CONTROL, STATUS, STATION, LEADER, TF}
    assert all(t["rows"] == STEPS for t in manifest["tables"])
    assert manifest["skipped_messages"] == {}

    odom = _read(tmp_path / "out" / f"formation1.quad1.odom.{fmt}").to_pydict()
    stamps = [BAG_START_NS + round(k * 0.1 * 1e9) for k in range(STEPS)]
    assert odom["log_time_ns"] == stamps and odom["stamp_ns"] == stamps
    np.testing.assert_allclose(odom["pose.pose.position.y"], [2.0 * k * 0.1 for k in range(STEPS)])
    assert [f"pose.covariance[{k}]" in odom for k in (0, 35, 36)] == [True, True, False]
    assert set(odom["child_frame_id"]) == {"quad1/base_link"}
    control = _read(tmp_path / "out" / f"formation1.quad1.control.{fmt}").to_pydict()
    np.testing.assert_allclose(control["thrust"], [1.0 + k * 0.1 for k in range(STEPS)])


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_sequences_of_messages_and_of_changing_length_are_indexed_columns(
        bags: Bags, fmt: str, tmp_path: Path) -> None:
    assert _export(bags.clean, fmt, tmp_path / "out") == 0
    tf = _read(tmp_path / "out" / f"tf.{fmt}").to_pydict()
    assert "stamp_ns" not in tf  # a TFMessage has no header of its own
    assert set(tf["transforms[1].child_frame_id"]) == {"formation1/quad2/base_link"}
    np.testing.assert_allclose(tf["transforms[0].transform.translation.x"],
                               [k * 0.1 for k in range(STEPS)])
    station = _read(tmp_path / "out" / f"formation1.ground_station.status.{fmt}").to_pydict()
    half = STEPS // 2
    assert station["covering[0]"] == [1] * STEPS
    assert station["covering[1]"] == [None] * half + [2] * half  # empty where it was shorter
    assert station["session"] == [SESSION] * STEPS


def test_parquet_and_csv_hold_the_same_tables(bags: Bags, tmp_path: Path) -> None:
    for fmt in ExportFormat:
        assert _export(bags.clean, fmt.value, tmp_path / fmt.value) == 0
    for topic in (ODOM, STATUS, STATION, TF):
        csv = _read(tmp_path / "csv" / table_name(topic, ExportFormat.CSV))
        parquet = _read(tmp_path / "parquet" / table_name(topic, ExportFormat.PARQUET))
        assert csv.column_names == parquet.column_names
        _assert_same_table(csv.select(["log_time_ns", *csv.column_names[-3:]]),
                           parquet.select(["log_time_ns", *csv.column_names[-3:]]))


def test_malformed_messages_are_skipped_counted_and_the_rest_exported_as_from_the_clean_bag(
        bags: Bags, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _export(bags.clean, "parquet", tmp_path / "clean") == 0
    assert _export(bags.malformed, "parquet", tmp_path / "malformed") == 0
    out = capsys.readouterr().out
    manifest = json.loads((tmp_path / "malformed" / "export.json").read_text())
    assert manifest["skipped_messages"] == bags.added
    assert set(manifest["skipped_reasons"]) == set(bags.added)
    assert f"skipped {sum(bags.added.values())} messages that could not be decoded" in out
    for topic in bags.added:
        assert f"  {topic}: {bags.added[topic]} (first at" in out
        name = table_name(topic, ExportFormat.PARQUET)
        _assert_same_table(_read(tmp_path / "malformed" / name), _read(tmp_path / "clean" / name))


def test_bad_input_is_one_clear_line_and_exit_2(
        bags: Bags, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _export(bags.clean, "xlsx", tmp_path / "a") == 2
    assert "unknown format 'xlsx' (expected one of csv, parquet)" in capsys.readouterr().err
    (tmp_path / "file").write_text("")
    assert _export(bags.clean, "csv", tmp_path / "file") == 2
    assert "exists and is not a folder" in capsys.readouterr().err
    assert _export(bags.clean, "csv", tmp_path / "b") == 0
    assert _export(bags.clean, "csv", tmp_path / "b") == 2
    assert "holds export.json, formation1.ground_station.status.csv" in capsys.readouterr().err
    assert _export(tmp_path / "nothing", "csv", tmp_path / "c") == 2
    assert "no such bag folder" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def test_an_existing_table_is_never_overwritten(bags: Bags, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "tf.csv").write_text("mine\n")
    assert _export(bags.clean, "csv", tmp_path / "out") == 2
    assert "holds tf.csv already" in capsys.readouterr().err
    assert (tmp_path / "out" / "tf.csv").read_text() == "mine\n"
    assert _export(bags.clean, "parquet", tmp_path / "out") == 0  # other names: no clash


def test_only_sequences_of_messages_or_strings_are_read_message_by_message() -> None:
    store = qf_typestore()
    assert flat_paths(store, "tf2_msgs/msg/TFMessage") == FlatLayout((), ("transforms",))
    odom = flat_paths(store, "nav_msgs/msg/Odometry")
    assert odom.nested == () and odom.columnar[:3] == (
        "header.stamp.sec", "header.stamp.nanosec", "header.frame_id")
    assert "pose.covariance" in odom.columnar
    assert flat_paths(store, "qf_interfaces/msg/GroundStationStatus").nested == (
        "covering_position", "offsets")


def test_a_topic_read_only_message_by_message_skips_what_rosbags_cannot_read(
        bags: Bags, tmp_path: Path) -> None:
    from qf_bag.columns import SkippedMessages
    from qf_bag.reader import read_messages

    bad = tmp_path / "bad_tf"
    with_malformed(bags.clean, bad, [TF])
    assert _export(bad, "parquet", tmp_path / "out") == 0
    by_rosbags = SkippedMessages()
    kept = sum(1 for _ in read_messages(bad, [TF], skipped=by_rosbags))
    manifest = json.loads((tmp_path / "out" / "export.json").read_text())
    assert manifest["skipped_messages"] == {TF: by_rosbags.counts[TF]}
    # a variant that only rewrites the stamp's nanosec is still a TFMessage: kept by both
    assert _read(tmp_path / "out" / "tf.parquet").num_rows == kept > STEPS
