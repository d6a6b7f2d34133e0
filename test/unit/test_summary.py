"""The run summary (qf_analysis.summary) against a message-by-message reading and the metrics.

* The summary of a run with a failover equals the one computed message by message
  from rosbags' own decoding (an independent reader), in the order received.
* The summary and the metrics agree on a run's formation errors: the final error
  is that of the last status the metrics read, and the largest error after the
  join is the largest per-phase maximum of the metrics.
* Malformed messages are left out and counted alike by the summary and by the
  message-by-message reading.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from malformed_bags import with_malformed
from synthetic_runs import MISSION_TEXT, SyntheticBag, build_plan_run

from qf_analysis.loading import load_run
from qf_analysis.metrics import run_metrics
from qf_analysis.summary import FORMATION_PHASES, QuadSummary, RunSummary, render, summarize
from qf_bag.columns import SkippedMessages
from qf_bag.reader import read_messages, topics

AGENT_STATUS = "qf_interfaces/msg/AgentStatus"
STATION_STATUS = "qf_interfaces/msg/GroundStationStatus"
CONTROL = "qf_interfaces/msg/ControlInput"


def summary_by_message(bag: Path) -> dict[str, Any]:
    """The summary, one decoded message at a time in receive order (the reference)."""
    last: dict[int, Any] = {}
    worst: dict[int, float] = {}
    sources: dict[int, list[str]] = {}
    positions: dict[int, np.ndarray] = {}
    notes: dict[int, list[str]] = {}
    best, pair = math.inf, None
    stamps: dict[int, list[float]] = {}
    statuses: dict[int, list[tuple[float, str, float]]] = {}  # (stamp, mode, control_rate)
    wanted = [t for t, (kind, _) in topics(bag).items()
              if kind in (AGENT_STATUS, STATION_STATUS, CONTROL)]
    skipped = SkippedMessages()
    start = math.nan  # the summary's times count from the first message it reads
    for item in read_messages(bag, wanted, skipped):
        start = item.timestamp_ns * 1e-9 if math.isnan(start) else start
        msg = item.message
        if item.msgtype == CONTROL:
            agent = int(item.topic.split("/")[2].removeprefix("quad"))
            stamps.setdefault(agent, []).append(msg.header.stamp.sec
                                                + msg.header.stamp.nanosec * 1e-9)
            continue
        if item.msgtype == STATION_STATUS:
            own = notes.setdefault(int(msg.formation), [])
            if msg.note and (not own or own[-1] != msg.note):
                own.append(msg.note)
            continue
        agent = int(msg.agent)
        last[agent] = msg
        statuses.setdefault(agent, []).append(
            (msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, msg.mode, msg.control_rate))
        if msg.command_source not in sources.setdefault(agent, []):
            sources[agent].append(msg.command_source)
        e = msg.formation_error
        if msg.phase in FORMATION_PHASES and msg.mode == "tracking":
            worst[agent] = max(worst.get(agent, 0.0), math.sqrt(e.x**2 + e.y**2 + e.z**2))
        p = np.array([msg.position.x, msg.position.y, msg.position.z])
        if np.all(np.isfinite(p)):
            positions[agent] = p
            for other, q in positions.items():
                d = float(np.linalg.norm(p - q))
                if other != agent and d < best:
                    best, pair = d, (min(agent, other), max(agent, other))
    quads = []
    for agent in sorted(last):
        msg = last[agent]
        e = msg.formation_error
        quads.append({"agent": agent, "formation": int(msg.formation), "scheme": msg.scheme,
                      "final_formation_error": math.sqrt(e.x**2 + e.y**2 + e.z**2),
                      "max_formation_error_after_join": worst.get(agent, math.nan),
                      "final_mode": msg.mode, "final_source": msg.command_source,
                      "sources_used": sources[agent], **control_stats(stamps.get(agent, [])),
                      "min_stable_rate_hz": msg.min_stable_rate,
                      **rate_stats(statuses[agent], start)})
    return {"quads": quads, "min_distance": best if pair else math.nan,
            "min_distance_pair": pair, "stations": notes, "clock": "", "layout": "",
            "real_time_factor": math.nan, "skipped_messages": dict(sorted(skipped.counts.items())),
            "file_notes": [], "clock_requested": "", "clock_reason": "", "clock_measurement": {}}


def rate_stats(statuses: list[tuple[float, str, float]], start: float) -> dict[str, Any]:
    """Lowest reported rate and the overrun of one agent's statuses, one at a time."""
    statuses = sorted(statuses)
    gaps = [b[0] - a[0] for a, b in zip(statuses, statuses[1:])]
    rates = [r for _, _, r in statuses if math.isfinite(r)]
    seconds, first = 0.0, math.nan
    for k, (t, mode, _) in enumerate(statuses):
        if mode == "overrun":
            seconds += gaps[k] if k < len(gaps) else float(np.median(gaps))
            first = t - start if math.isnan(first) else first
    return {"lowest_control_rate_hz": min(rates) if rates else math.nan,
            "overrun_seconds": pytest.approx(seconds),
            "first_overrun_s": pytest.approx(first, nan_ok=True)}


def without_reasons(summary: RunSummary) -> dict[str, Any]:
    """The summary as plain data, without the reasons (each reader words its own)."""
    entries = summary.to_dict()
    del entries["skipped_reasons"]
    return entries


def control_stats(stamps: list[float], period: float = 0.01) -> dict[str, Any]:
    t = sorted(stamps)
    if len(t) < 2:
        return {"control_rate_hz": math.nan, "missed_control_periods": 0}
    missed = sum(max(round((b - a) / period) - 1, 0) for a, b in zip(t, t[1:]))
    return {"control_rate_hz": pytest.approx((len(t) - 1) / (t[-1] - t[0])),
            "missed_control_periods": missed}


@pytest.fixture(scope="module")
def mission_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("summary") / "synthetic.yaml"
    path.write_text(MISSION_TEXT)
    return path


def test_summary_equals_the_message_by_message_reading(mission_file: Path) -> None:
    bag = build_plan_run(mission_file.parent / "failover", mission_file)
    summary = summarize(bag)
    assert without_reasons(summary) == summary_by_message(bag)
    assert [q.sources_used for q in summary.quads][1] == ["none", "ground_station", "relay:quad1"]
    assert list(summary.stations) == [1, 2]


def test_malformed_messages_are_skipped_alike_by_the_summary_and_rosbags(
        mission_file: Path) -> None:
    bag = build_plan_run(mission_file.parent / "clean", mission_file, odom_hz=5.0,
                         control_hz=5.0)
    topics = ["/formation1/quad1/control", "/formation1/quad2/status",
              "/formation2/ground_station/status"]
    added = with_malformed(bag, mission_file.parent / "malformed", topics)
    summary = summarize(mission_file.parent / "malformed")
    assert summary.skipped_messages == dict(sorted(added.items()))
    assert without_reasons(summary) == summary_by_message(mission_file.parent / "malformed")
    assert render(summary).splitlines()[-4:] == [
        f"skipped {sum(added.values())} messages that could not be decoded (left out of the "
        "summary):"] + [f"  {t}: {added[t]} (first {summary.skipped_reasons[t]})"
                        for t in sorted(topics)]


def test_summary_and_metrics_agree_on_the_formation_errors(mission_file: Path) -> None:
    bag = build_plan_run(mission_file.parent / "steady", mission_file, failover=False)
    summary = summarize(bag)
    run = load_run(bag)
    metrics = run_metrics(run)
    assert [q.agent for q in summary.quads] == sorted(run.quads) == list(range(1, 8))
    for q in summary.quads:
        status = run.quads[q.agent].status
        final = float(np.linalg.norm(status.formation_error[np.argmax(status.receive_t)]))
        assert q.final_formation_error == pytest.approx(final, abs=1e-12)
        rows = [r for r in metrics["formation_error"]["per_agent"] if r["agent"] == q.agent]
        after_join = max(r["max_m"] for r in rows if r["phase"] in FORMATION_PHASES)
        assert q.max_formation_error_after_join == pytest.approx(after_join, abs=1e-12)
        last_phase = next(r for r in rows if r["phase"] == status.phase[-1])
        assert q.final_formation_error <= last_phase["max_m"] + 1e-12


def test_summary_json_keys(mission_file: Path, tmp_path: Path) -> None:
    bag = build_plan_run(tmp_path / "run", mission_file, failover=False, odom_hz=5.0,
                         control_hz=5.0)
    data = json.loads(json.dumps(summarize(bag).to_dict(), default=float))
    assert list(data) == ["quads", "min_distance", "min_distance_pair", "stations", "clock",
                          "layout", "real_time_factor", "skipped_messages", "skipped_reasons",
                          "file_notes", "clock_requested", "clock_reason", "clock_measurement"]
    assert data["skipped_messages"] == {} and data["skipped_reasons"] == {}
    assert list(data["quads"][0]) == ["agent", "formation", "scheme", "final_formation_error",
                                      "max_formation_error_after_join", "final_mode",
                                      "final_source", "sources_used", "control_rate_hz",
                                      "missed_control_periods", "min_stable_rate_hz",
                                      "lowest_control_rate_hz", "overrun_seconds",
                                      "first_overrun_s"]
    assert data["quads"][0]["control_rate_hz"] == pytest.approx(5.0, rel=0.05)
    a, b = data["min_distance_pair"]
    assert a < b and data["min_distance"] > 0 and data["stations"] == {"1": [], "2": []}


def test_the_rendered_table_has_one_line_per_quadcopter_and_the_distance() -> None:
    summary = RunSummary(
        [QuadSummary(1, 1, "servo", 0.0123, 5.0, "tracking", "ground_station",
                     ["none", "ground_station"]),
         QuadSummary(12, 2, "model_following", 1.5, math.nan, "landed", "none", ["none"])],
        13.4567, (1, 12), {1: ["took over"]}, "lockstep", "per-node", 3.25)
    summary.quads[0].control_rate_hz, summary.quads[0].missed_control_periods = 100.0, 2
    assert render(summary).splitlines() == [
        "clock lockstep, layout per-node, real-time factor 3.25",
        "quad  formation  scheme           final error [m]  max error after join [m]  "
        "mode      control [Hz]  missed  sources",
        "quad1      1      servo                      0.012                     5.000  "
        "tracking         100.0       2  none, ground_station",
        "quad12     2      model_following            1.500                       nan  "
        "landed             nan       0  none",
        "minimum distance between quadcopters: 13.46 m (quad1, quad12)"]


def test_an_empty_run_has_an_empty_summary(tmp_path: Path) -> None:
    b = SyntheticBag()
    b.leader(1, 0.0, (0, 0, 0))
    summary = summarize(b.write(tmp_path / "bag"))
    assert summary.quads == [] and summary.stations == {} and summary.min_distance_pair is None
    assert math.isnan(summary.min_distance)
    assert render(summary).count("\n") == 0


def test_control_periods_count_rate_and_missed_periods() -> None:
    from qf_analysis.summary import control_periods

    stamps = np.array([0.0, 0.01, 0.02, 0.05, 0.06])  # 0.03 and 0.04 missing
    rate, missed = control_periods(stamps, 0.01)
    assert rate == pytest.approx(4 / 0.06)
    assert missed == 2
    assert control_periods(np.array([1.0]), 0.01)[1] == 0


def test_an_overrun_is_counted_from_its_statuses_and_named_in_the_table(tmp_path: Path) -> None:
    b = SyntheticBag()
    for k in range(50):  # 10 Hz for 5 s; overrun from 2.0 s to 3.4 s, the rate down to 9 Hz
        t = 0.1 * k
        over = 20 <= k < 35
        b.status(1, 1, t, scheme="servo", source="ground_station",
                 mode="overrun" if over else "tracking", station="formation1/ground_station",
                 phase="track", command_age=0.05, commanded=(0, 0, 10), position=(0, 0, 10),
                 control_rate=9.0 + 0.1 * (k - 20) if over else 100.0)
        b.status(1, 2, t, scheme="servo", source="ground_station", mode="tracking",
                 station="formation1/ground_station", phase="track", command_age=0.05,
                 commanded=(10, 0, 10), position=(10, 0, 10))
    summary = summarize(b.write(tmp_path / "bag"))
    over, steady = summary.quads
    assert over.overrun_seconds == pytest.approx(1.5)
    assert over.first_overrun_s == pytest.approx(2.0)
    assert over.lowest_control_rate_hz == pytest.approx(9.0)
    assert over.min_stable_rate_hz == pytest.approx(17.2)
    assert steady.overrun_seconds == 0.0 and math.isnan(steady.first_overrun_s)
    assert ("OVERRUN quad1: 1.5 s below its minimum stable control rate 17.2 Hz from 2.0 s "
            "(bag time), down to 9.0 Hz; it ended tracking") in render(summary).splitlines()
    assert not any("quad2" in line for line in render(summary).splitlines()
                   if line.startswith("OVERRUN"))


def test_a_bag_recorded_before_the_rate_fields_reads_them_as_nan(tmp_path: Path) -> None:
    from qf_bag.typestore import qf_msg_dir, qf_typestore

    old = tmp_path / "msg"
    old.mkdir()
    for path in qf_msg_dir().glob("*.msg"):
        text = path.read_text()
        if path.stem == "AgentStatus":  # as it was before control_rate came
            text = text[:text.index("# control rate achieved")]
        (old / path.name).write_text(text)
    b = SyntheticBag()
    b.store = qf_typestore(old)
    b.types = b.store.types
    T = b.types
    for k in range(5):
        msg = T[AGENT_STATUS](
            header=b.header(0.1 * k), agent=1, formation=1, scheme="servo",
            command_source="ground_station", mode="tracking", station="", phase="track",
            command_age=0.0, commanded_position=b.point((0, 0, 10)),
            reference=b.point((0, 0, 10)), position=b.point((0, 0, 10)), yaw=0.0,
            tracking_error=b.vector((0, 0, 0)), formation_error=b.vector((0, 0, 0)),
            control_effort=0.0, nearest_neighbour=0, nearest_neighbour_distance=math.nan,
            geofence_clamped=False, separation_hold=False, refused_inputs=0,
            refused_unsigned=0, refused_bad_signature=0, refused_replayed=0,
            refused_out_of_window=0, odometry_age=0.0, odometry_lost=False)
        b.add("/formation1/quad1/status", AGENT_STATUS, 0.1 * k, msg)
    bag = b.write(tmp_path / "bag")
    run = load_run(bag)
    assert np.all(np.isnan(run.quads[1].status.control_rate))
    (quad,) = summarize(bag).quads
    assert math.isnan(quad.min_stable_rate_hz) and math.isnan(quad.lowest_control_rate_hz)
    assert quad.overrun_seconds == 0.0


def test_a_quadcopter_landed_on_command_has_arrived_one_landed_alone_has_not() -> None:
    from qf_bringup.session import verdict

    def quad(agent: int, mode: str, source: str, error: float) -> QuadSummary:
        return QuadSummary(agent, 1, "servo", error, 0.1, mode, source, [source])

    def judged(*quads: QuadSummary) -> int:
        summary = RunSummary(list(quads), 30.0, (1, 2), {})
        return verdict(summary, "test", flown=True, expected=[q.agent for q in quads],
                       lost=(), tolerance=1.0)

    in_slot = quad(1, "tracking", "ground_station", 0.01)
    assert judged(in_slot, quad(2, "landed", "ground_station", 30.0)) == 0  # a land goal
    assert judged(in_slot, quad(2, "landed", "relay:quad1", 30.0)) == 0  # told by a relay
    assert judged(in_slot, quad(2, "landed", "none", 30.0)) == 1  # landed hearing no one
    assert judged(in_slot, quad(2, "holding", "ground_station", 30.0)) == 1
