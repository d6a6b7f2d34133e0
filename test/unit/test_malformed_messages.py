"""Every reader of a bag skips a message it cannot decode, counts it, and reads the rest.

A synthetic run (:func:`synthetic_runs.build_plan_run`) is copied with malformed
messages (:mod:`malformed_bags`: cut, random, a string length past the end) on an
odometry, a control, an uplink, an agent status and a station status topic. Each
reader must give for the copy what it gives for the original, plus the count of
skipped messages per topic: qf_bag's message reader and serialized-message filter,
the analysis (``load_run``, ``analyze_bag.py``), the run summary and verdict at the
end of ``run_mission.py``, ``play_bag.py`` and the benchmark's bag reading. An
unexpected failure of the summary is one line naming the bag, never a traceback.
"""

from __future__ import annotations

import dataclasses
import json
import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from malformed_bags import malformed_variants, with_malformed
from rosbags.highlevel import AnyReader
from synthetic_runs import (
    BAG_START_NS,
    MISSION_TEXT,
    SyntheticBag,
    build_plan_run,
    offered_qos,
    tool,
)

from qf_analysis.loading import load_run
from qf_analysis.metrics import run_metrics
from qf_analysis.summary import summarize
from qf_bag.columns import SkippedMessages
from qf_bag.reader import read_messages, well_formed
from qf_bag.writer import BagWriter
from qf_bench.bags import read_bag
from qf_bringup import session

ODOM, CONTROL = "/formation1/quad1/odom", "/formation1/quad1/control"
UPLINK, STATUS = "/formation1/quad2/uplink", "/formation2/quad5/status"
STATION = "/formation2/ground_station/status"
MALFORMED_ON = (ODOM, CONTROL, UPLINK, STATUS, STATION)
SUMMARY_TOPICS = (CONTROL, STATUS, STATION)
"""What the run summary reads of those (status, heartbeats, control)."""
AGENTS = range(1, 8)
PROG = "run_mission"
DOMAIN_ID = 109
"""ROS domain of the replay: above the integration tests' 1..100, apart from other unit tests'."""


@dataclasses.dataclass(frozen=True)
class Bags:
    clean: Path
    malformed: Path
    added: dict[str, int]
    mission: Path


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> Bags:
    root = tmp_path_factory.mktemp("malformed")
    mission = root / "synthetic.yaml"
    mission.write_text(MISSION_TEXT)
    clean = build_plan_run(root / "clean", mission, odom_hz=10.0, control_hz=10.0)
    added = with_malformed(clean, root / "malformed", MALFORMED_ON)
    return Bags(clean, root / "malformed", added, mission)


def _assert_same(got: Any, expected: Any, what: str) -> None:
    """Dataclasses of arrays field by field, dicts key by key, arrays elementwise."""
    if dataclasses.is_dataclass(expected):
        for f in dataclasses.fields(expected):
            _assert_same(getattr(got, f.name), getattr(expected, f.name), f"{what}.{f.name}")
    elif isinstance(expected, dict):
        assert got.keys() == expected.keys(), what
        for key in expected:
            _assert_same(got[key], expected[key], f"{what}[{key}]")
    elif isinstance(expected, np.ndarray):
        np.testing.assert_array_equal(got, expected, err_msg=what)
    else:
        assert got == expected, what


def test_read_messages_skips_and_counts_what_rosbags_cannot_deserialize(bags: Bags) -> None:
    skipped = SkippedMessages()
    got = [(m.topic, m.timestamp_ns) for m in read_messages(bags.malformed, skipped=skipped)]
    assert got == [(m.topic, m.timestamp_ns) for m in read_messages(bags.clean)]
    assert skipped.counts == bags.added
    assert all(skipped.first[t][1] for t in bags.added)


def test_well_formed_keeps_exactly_the_messages_of_the_clean_bag(bags: Bags) -> None:
    def recorded(path: Path, kept: SkippedMessages | None = None) -> list[tuple[str, int, bytes]]:
        with AnyReader([path]) as reader:
            raw = ((c.topic, c.msgtype, t, bytes(d)) for c, t, d in reader.messages())
            return [(topic, t, d) for topic, _, t, d in well_formed(reader.typestore, raw, kept,
                                                                       lookahead=500)]

    skipped = SkippedMessages()
    assert recorded(bags.malformed, skipped) == recorded(bags.clean)
    assert skipped.counts == bags.added


def test_load_run_leaves_malformed_messages_out_of_every_series(bags: Bags) -> None:
    clean, run = load_run(bags.clean), load_run(bags.malformed)
    assert run.skipped.counts == bags.added
    assert clean.skipped.counts == {}
    assert run.topic_counts == {t: (kind, n + bags.added.get(t, 0))
                                for t, (kind, n) in clean.topic_counts.items()}
    for part in ("quads", "stations", "leaders", "clocks", "topic_stats"):
        _assert_same(getattr(run, part), getattr(clean, part), part)


def test_metrics_of_the_rest_equal_the_clean_run_and_count_the_skipped(bags: Bags) -> None:
    clean, metrics = run_metrics(load_run(bags.clean)), run_metrics(load_run(bags.malformed))
    assert metrics["skipped_messages"] == bags.added and clean["skipped_messages"] == {}
    assert set(metrics["skipped_reasons"]) == set(bags.added)
    differ = {"bag", "topics", "skipped_messages", "skipped_reasons"}
    assert ({k: v for k, v in metrics.items() if k not in differ}
            == {k: v for k, v in clean.items() if k not in differ})


def test_analyze_bag_exits_0_and_reports_the_skipped_messages(
        bags: Bags, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "analysis"
    assert tool("analyze_bag").main([str(bags.malformed), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    total = sum(bags.added.values())
    assert f"skipped {total} messages that could not be decoded" in printed
    report = (out / "report.md").read_text()
    assert f"Skipped {total} messages that could not be decoded" in report
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["skipped_messages"] == bags.added
    for topic, count in bags.added.items():
        assert f"  {topic}: {count} (" in printed
        assert f"- `{topic}`: {count} (first at " in report


def test_the_summary_is_that_of_the_clean_run_with_the_counts(bags: Bags) -> None:
    clean, summary = summarize(bags.clean).to_dict(), summarize(bags.malformed).to_dict()
    expected = {t: n for t, n in bags.added.items() if t in SUMMARY_TOPICS}
    assert summary.pop("skipped_messages") == expected and clean.pop("skipped_messages") == {}
    assert set(summary.pop("skipped_reasons")) == set(expected)
    clean.pop("skipped_reasons")
    assert summary == clean


def test_the_run_verdict_comes_from_the_messages_that_could_be_read(
        bags: Bags, capsys: pytest.CaptureFixture[str]) -> None:
    verdicts = []
    for bag in (bags.clean, bags.malformed):
        summary = session.summarize_run(bag, bags.mission, PROG, clock="lockstep",
                                        layout="per-formation", real_time_factor=2.0)
        assert summary is not None
        verdicts.append(session.verdict(summary, PROG, flown=True, expected=AGENTS, lost=(),
                                        tolerance=5.0))
    printed = capsys.readouterr()
    assert verdicts == [0, 0] and PROG not in printed.err
    total = sum(n for t, n in bags.added.items() if t in SUMMARY_TOPICS)
    assert printed.out.count(f"skipped {total} messages that could not be decoded") == 1
    for topic in SUMMARY_TOPICS:
        assert f"  {topic}: {bags.added[topic]} (first at " in printed.out
    entries = json.loads((bags.malformed / "summary.json").read_text())
    assert entries["skipped_messages"] == {t: bags.added[t] for t in sorted(SUMMARY_TOPICS)}
    assert entries["clock"] == "lockstep" and entries["real_time_factor"] == 2.0


def test_an_unexpected_summary_failure_is_one_line_naming_the_bag_and_exit_1(
        bags: Bags, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    def broken(_bag: Path) -> None:
        raise RuntimeError("the summary broke")

    monkeypatch.setattr(session, "summarize", broken)
    summary = session.summarize_run(bags.clean, bags.mission, PROG, clock="wall",
                                    layout="per-node", real_time_factor=1.0)
    assert summary is None
    assert session.verdict(summary, PROG, flown=True, expected=AGENTS, lost=(),
                           tolerance=5.0) == 1
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1
    assert str(bags.clean) in lines[0] and "RuntimeError: the summary broke" in lines[0]


def test_a_bag_that_cannot_be_read_at_all_is_one_line_and_exit_1(
        tmp_path: Path, bags: Bags, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 9}\n")
    summary = session.summarize_run(bag, bags.mission, PROG, clock="wall", layout="per-node",
                                    real_time_factor=1.0)
    assert summary is None
    assert session.verdict(summary, PROG, flown=True, expected=AGENTS, lost=(),
                           tolerance=5.0) == 1
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and str(bag) in lines[0] and "cannot read the bag" in lines[0]


def test_a_summary_not_written_or_printed_keeps_its_verdict(
        bags: Bags, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    def unprintable(_summary: object) -> str:
        raise ValueError("no table")

    def refuse(_entries: dict[str, Any]) -> None:
        raise KeyError("host")

    monkeypatch.setattr(session, "render", unprintable)
    summary = session.summarize_run(bags.malformed, bags.mission, PROG, clock="wall",
                                    layout="per-node", real_time_factor=1.0, on_summary=refuse)
    assert summary is not None and len(summary.quads) == len(AGENTS)
    assert session.verdict(summary, PROG, flown=True, expected=AGENTS, lost=(),
                           tolerance=5.0) == 0
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2
    assert "summary.json not written: KeyError" in lines[0] and str(bags.malformed) in lines[0]
    assert "summary not printed: ValueError: no table" in lines[1]


def test_a_quadcopter_whose_every_status_is_malformed_fails_the_verdict_by_name(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    b = SyntheticBag()
    for agent in (1, 2):
        b.status(1, agent, 0.0, scheme="servo", source="ground_station", mode="tracking",
                 station="formation1/ground_station", phase="hover", command_age=0.0,
                 commanded=(0, 0, 10), position=(10 * agent, 0, 10))
    *_, (_, topic, msgtype, quad2) = b.items
    raw = bytes(b.store.serialize_cdr(quad2, msgtype))
    b.items.pop()
    with BagWriter(tmp_path / "bag", b.store) as bag:
        for t_ns, name, kind, msg in b.items:
            bag.add_topic(name, kind, (offered_qos(),))
            bag.write(name, t_ns, bytes(b.store.serialize_cdr(msg, kind)))
        bag.add_topic(topic, msgtype, (offered_qos(),))
        for k, bad in enumerate(malformed_variants(raw, random.Random(2))):
            bag.write(topic, BAG_START_NS + k, bad)
    summary = summarize(tmp_path / "bag")
    assert [q.agent for q in summary.quads] == [1] and summary.skipped_messages == {topic: 5}
    assert session.verdict(summary, PROG, flown=True, expected=[1, 2], lost=(),
                           tolerance=1.0) == 1
    assert "no status read from quad2" in capsys.readouterr().err


def test_the_bench_reads_the_rest_and_counts_the_skipped_per_kind(bags: Bags) -> None:
    clean, got = read_bag(bags.clean), read_bag(bags.malformed)
    assert got.skipped.counts == {t: bags.added[t] for t in (ODOM, CONTROL, UPLINK)}
    assert {k.kind: k.skipped for k in got.kinds} == {"uplink": bags.added[UPLINK],
                                                      "odom": bags.added[ODOM],
                                                      "control": bags.added[CONTROL]}
    assert [dataclasses.replace(k, skipped=0) for k in got.kinds] == clean.kinds
    _assert_same(got.control, clean.control, "control")
    np.testing.assert_array_equal(got.latency_ns, clean.latency_ns)
    assert (got.span_s, got.quads, got.window_ns) == (clean.span_s, clean.quads, clean.window_ns)


def test_play_bag_publishes_the_rest_and_says_how_many_it_skipped(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    b = SyntheticBag()
    for k in range(20):
        b.control(1, 1, 0.01 * k, (float(k), 0.0, 0.0, 0.0))
    added = with_malformed(b.write(tmp_path / "clean"), tmp_path / "bag", [CONTROL])
    monkeypatch.setenv("ROS_DOMAIN_ID", str(DOMAIN_ID))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    assert tool("play_bag").main([str(tmp_path / "bag"), "--delay", "0", "--rate", "10"]) == 0
    printed = capsys.readouterr().out
    assert "published 20 messages" in printed
    assert (f"skipped {added[CONTROL]} messages that could not be decoded (not published): "
            f"{CONTROL}: {added[CONTROL]} (first at ") in printed
