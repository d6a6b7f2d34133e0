"""qf_bag.mcap_scan: the same messages as rosbags, from every split and chunk compression.

Bags are written by qf's own :class:`qf_bag.writer.BagWriter` (small chunks, so a
topic spans many; two splits, as a restarted recorder leaves them) and read both
by :func:`scan_messages` and by rosbags (:func:`qf_bag.reader.read_messages`):
every topic's log times and serialized bytes must be equal. A split that was
never closed is refused by the scanner, and :func:`read_columns` then reads the
bag through rosbags as before.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from qf_bag import columns
from qf_bag.columns import read_columns
from qf_bag.errors import BagError
from qf_bag.mcap_scan import ScanError, scan_messages
from qf_bag.splits import split_files
from qf_bag.typestore import qf_typestore
from qf_bag.writer import BagWriter, ChunkPolicy

POINT = "geometry_msgs/msg/PointStamped"
TOPICS = ("/formation1/quad1/point", "/formation2/quad4/point", "/formation1/not_read")


def _write(path: Path, compression: str, splits: int = 2) -> Path:
    store = qf_typestore()
    make = store.types[POINT]
    header = store.types["std_msgs/msg/Header"]
    stamp = store.types["builtin_interfaces/msg/Time"]
    point = store.types["geometry_msgs/msg/Point"]
    policy = ChunkPolicy(period_ns=50_000_000, compression=compression, sync=False)
    for split in range(splits):
        with BagWriter(path, store, append=True, policy=policy) as bag:
            for k in range(300):
                t_ns = (split * 300 + k) * 10_000_000
                topic = TOPICS[k % len(TOPICS)]
                if not bag.has_topic(topic):
                    bag.add_topic(topic, POINT, ())
                msg = make(header=header(stamp=stamp(sec=k, nanosec=split), frame_id=topic),
                           point=point(x=float(k), y=float(split), z=-1.0))
                bag.write(topic, t_ns, bytes(store.serialize_cdr(msg, POINT)))
    return path


def _by_rosbags(path: Path, topics: set[str]) -> dict[str, tuple[list[int], list[bytes]]]:
    found: dict[str, tuple[list[int], list[bytes]]] = {t: ([], []) for t in topics}
    with AnyReader([path]) as reader:
        wanted = [c for c in reader.connections if c.topic in topics]
        for connection, t_ns, raw in reader.messages(connections=wanted):
            found[connection.topic][0].append(t_ns)
            found[connection.topic][1].append(bytes(raw))
    return found


@pytest.mark.parametrize("compression", ["zstd", "lz4", ""])
def test_scan_reads_what_rosbags_reads(tmp_path: Path, compression: str) -> None:
    bag = _write(tmp_path / "bag", compression)
    files = split_files(bag)
    assert len(files) == 2
    wanted = set(TOPICS[:2])
    scanned = scan_messages(files, wanted)
    expected = _by_rosbags(bag, wanted)
    assert {t: len(v[0]) for t, v in scanned.items()} == {t: 200 for t in wanted}
    for topic in wanted:
        assert scanned[topic][0] == expected[topic][0], topic
        assert [bytes(d) for d in scanned[topic][1]] == expected[topic][1], topic


def test_read_columns_takes_the_scan_and_agrees_with_rosbags(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    bag = _write(tmp_path / "bag", "zstd")
    select = lambda topic, _type: ("point.x", "header.frame_id") if topic in TOPICS[:2] else ()  # noqa: E731
    fast = read_columns(bag, select)
    monkeypatch.setattr(columns, "_scan", lambda _path, _batches: (None, ()))  # rosbags only
    slow = read_columns(bag, select)
    assert fast.topics == slow.topics
    for topic in TOPICS[:2]:
        got, expected = fast.columns[topic], slow.columns[topic]
        assert got.timestamp_ns.tolist() == expected.timestamp_ns.tolist()
        for path, column in expected.fields.items():
            assert got.fields[path].tolist() == column.tolist(), (topic, path)


def _outcome(bag: Path) -> object:
    select = lambda topic, _type: ("point.x",) if topic in TOPICS[:2] else ()  # noqa: E731
    try:
        read = read_columns(bag, select)
    except BagError as error:
        return type(error)
    return {t: c.fields["point.x"].tolist() for t, c in read.columns.items()}


def test_a_split_never_closed_is_left_to_rosbags(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    bag = _write(tmp_path / "bag", "zstd", splits=1)
    (split,) = split_files(bag)
    whole = split.read_bytes()
    split.write_bytes(whole[:len(whole) * 2 // 3])  # a writer killed mid-run
    with pytest.raises(ScanError, match="truncated|data end"):
        scan_messages([split], set(TOPICS))
    scanned, notes = columns._scan(bag, dict.fromkeys(TOPICS[:2]))  # type: ignore[arg-type]
    assert scanned is None and "read with rosbags instead" in notes[0]
    with_scan = _outcome(bag)
    monkeypatch.setattr(columns, "_scan", lambda _path, _batches: (None, ()))
    assert with_scan == _outcome(bag)  # what rosbags makes of it, either way


def test_a_damaged_chunk_is_refused_not_crashed_on(tmp_path: Path) -> None:
    bag = _write(tmp_path / "bag", "zstd", splits=1)
    (split,) = split_files(bag)
    damaged = bytearray(split.read_bytes())
    at = len(damaged) // 4  # inside the data section's chunks
    damaged[at:at + 64] = bytes(64)  # a damaged disk block
    split.write_bytes(bytes(damaged))
    with pytest.raises(ScanError):
        scan_messages([split], set(TOPICS))


def test_a_file_that_is_not_mcap_is_refused(tmp_path: Path) -> None:
    other = tmp_path / "x.mcap"
    other.write_bytes(b"SQLite format 3\x00" + bytes(100))
    with pytest.raises(ScanError, match="not an MCAP file"):
        scan_messages([other], {"/a"})
