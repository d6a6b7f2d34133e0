"""The benchmark's pure parts on synthetic stamps and results (qf_bench).

* Stamp statistics: rates, missed periods (gaps over 1.5 periods), jitter,
  latency pairing with the latest odometry at or before a control's stamp,
  losses from sequence numbers.
* The plan: fleet shapes and process counts per layout.
* /proc usage over a window of snapshots.
* The table, the text report (lockstep absent says so) and the docs writer.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from qf_bench import report, stats, suite
from qf_bench.procs import Snapshot, usage

MS = 1_000_000  # ns
T0 = 1_700_000_000 * 1_000_000_000  # an epoch stamp [ns]


def regular(count: int, period_ms: float = 10.0, start: int = T0) -> stats.IntArray:
    return start + np.round(np.arange(count) * period_ms * MS).astype(np.int64)


def test_regular_stamps_keep_the_rate_and_miss_nothing() -> None:
    result = stats.period_stats(regular(1001), 0.01)
    assert result.rate_hz == pytest.approx(100.0)
    assert (result.missed, result.periods) == (0, 1000)
    assert result.jitter_p99_ms == pytest.approx(0.0, abs=1e-6)
    assert result.held_pct == 100.0


def test_a_gap_of_three_periods_misses_two_and_one_of_1_4_misses_none() -> None:
    stamps = np.concatenate([regular(11), regular(10, start=T0 + 130 * MS)])  # gap 30 ms
    result = stats.period_stats(stamps, 0.01)
    assert result.missed == 2
    assert result.periods == 10 + 3 + 9
    assert result.missed_pct == pytest.approx(100 * 2 / 22)
    late = np.array([T0, T0 + 10 * MS, T0 + 24 * MS, T0 + 34 * MS])  # one gap of 1.4 periods
    assert stats.period_stats(late, 0.01).missed == 0
    assert stats.period_stats(late, 0.01).jitter_p99_ms == pytest.approx(4.0, rel=0.05)


def test_pooled_streams_sum_missed_periods_and_average_rates() -> None:
    fast, gappy = regular(101), np.concatenate([regular(51), regular(50, start=T0 + 540 * MS)])
    pooled = stats.pooled_period_stats([fast, gappy], 0.01)
    assert pooled.missed == 3
    assert pooled.samples == 202
    assert pooled.rate_hz == pytest.approx((100.0 + 100 / 1.03) / 2)


def test_too_few_stamps_give_no_rate_and_a_bad_period_is_refused() -> None:
    assert math.isnan(stats.period_stats(regular(1), 0.01).rate_hz)
    with pytest.raises(ValueError, match="expected > 0 s"):
        stats.period_stats(regular(5), 0.0)


def test_latency_pairs_each_control_with_the_latest_odometry_at_or_before_its_stamp() -> None:
    odom = np.array([T0, T0 + 10 * MS, T0 + 20 * MS])
    control = np.array([T0 - 1 * MS, T0 + 10 * MS, T0 + 15 * MS, T0 + 29 * MS])
    received = control + 2 * MS
    latency = stats.pair_latency(odom[::-1], control, received)  # odometry order does not matter
    # the first control precedes every odometry: left out
    assert latency.tolist() == [2 * MS, 7 * MS, 11 * MS]
    assert stats.percentiles_ms(latency, (50.0,)) == [pytest.approx(7.0)]
    with pytest.raises(ValueError, match="equal shapes"):
        stats.pair_latency(odom, control, received[:2])


def test_sequence_numbers_count_gaps_as_losses_and_duplicates_once() -> None:
    assert stats.sequence_counts([5, 6, 8, 8, 9, 12]) == (8, 5)
    assert stats.sequence_counts([]) == (0, 0)


def test_ratios_of_missing_or_zero_baselines_are_nan() -> None:
    assert stats.ratio(3.0, 1.5) == 2.0
    assert math.isnan(stats.ratio(3.0, 0.0))
    assert math.isnan(stats.ratio(float("nan"), 1.0))


@pytest.mark.parametrize(("quads", "shape"), [(7, (1, 7)), (14, (2, 7)), (49, (7, 7)),
                                              (100, (10, 10)), (200, (20, 10)), (13, (13, 1))])
def test_fleet_shapes_keep_formations_small(quads: int, shape: tuple[int, int]) -> None:
    assert suite.fleet_shape(quads) == shape


def test_process_counts_follow_the_layout() -> None:
    assert suite.process_count("per-node", 100, 10, 2) == 211
    assert suite.process_count("per-quadcopter", 7, 2, 2) == 10
    assert suite.process_count("per-formation", 100, 10, 2) == 21
    assert suite.process_count("pool", 100, 10, 2) == 13


def test_usage_counts_cpu_inside_the_window_and_the_peak_memory() -> None:
    snaps = [Snapshot(0.0, {1: 1.0}, {1: 100}), Snapshot(1.0, {1: 2.0, 2: 0.5}, {1: 100, 2: 50}),
             Snapshot(2.0, {1: 3.0, 2: 1.0}, {1: 120, 2: 50}), Snapshot(9.0, {1: 9.0}, {1: 1})]
    cpu, peak, processes = usage(snaps, 0.5, 2.5)
    assert cpu == pytest.approx((3.0 - 2.0) + (1.0 - 0.5))
    assert (peak, processes) == (170, 2)


def result(lockstep: bool = False) -> dict[str, Any]:
    ok = {"layout": "per-node", "quads": 7, "status": "ok", "reason": "", "processes": 18,
          "rate_hz": 99.5, "missed_pct": 0.05, "jitter_p99_ms": 1.2, "jitter_ratio": 1.5,
          "cpu_pct_per_quad": 10.0, "cpu_pct_per_quad_ratio": 1.0, "rss_mb_per_quad": 90.0,
          "rss_mb_per_quad_ratio": 1.0, "real_time": True,
          "kinds": [{"kind": "uplink", "published": 10, "recorded": 9, "recorded_pct": 90.0,
                     "exact": True}], "mb_per_quad_minute": 1.5, "mb_per_quad_minute_ratio": 1.0}
    runs = [ok, {"layout": "per-node", "quads": 100, "status": "skipped",
                 "reason": "211 processes > 40"}]
    lock = ({"available": True, "rows": [{"layout": "pool", "quads": 7, "status": "ok",
                                          "reason": "", "real_time_factor": 0.8, "ratio": 1.0}]}
            if lockstep else {"available": False, "reason": "no --clock", "rows": []})
    return {"machine": {"nproc": 2, "cpu_model": "test", "python": "3.11",
                        "load_average_start": [1.0, 1.0, 1.0], "load_average_end": [2, 2, 2]},
            "started_utc": "2026-12-14T00:00:00Z", "wall": runs,
            "largest_real_time": suite.largest_real_time(runs, ("per-node",)),
            "pingpong": {"timer": {"jitter_p99_ms": 0.8, "missed_pct": 0.0}},
            "latency": {"qf": {"layout": "per-node", "quads": 7, "p50_ms": 6.0, "p99_ms": 12.0,
                               "samples": 100},
                        "pingpong": {"p50_ms": 1.0, "p99_ms": 3.0, "samples": 100},
                        "ratio_p50": 6.0, "ratio_p99": 4.0},
            "recorder": {"runs": [{**ok, "ratio": 1.0}]}, "lockstep": lock,
            "analysis": {"error": "no run finished"}}


def test_the_table_pads_columns_and_shows_missing_numbers_as_a_dash() -> None:
    text = report.table(("name", "value"), [["a", 1.0], ["long name", float("nan")]])
    lines = text.splitlines()
    assert lines[0] == "name       value"
    assert lines[2] == "a           1.00"
    assert lines[3] == "long name      -"
    markdown = report.table(("name", "value"), [["a", None]], markdown=True)
    assert markdown.splitlines()[2] == "| a | - |"


def test_the_report_says_lockstep_is_not_available_and_names_skipped_sizes() -> None:
    text = report.render_text(result())
    assert "(c) lockstep real-time factor\nnot available in this tree" in text
    assert "skipped: 211 processes > 40" in text
    assert "per-node 7" in text  # largest fleet held in real time
    assert "6.00" in text and "4.00" in text  # the latency ratios


def test_the_docs_writer_writes_the_page_and_the_figure_it_links(tmp_path: Path) -> None:
    written = report.write_docs(result(lockstep=True), tmp_path)
    page = (tmp_path / "performance.md").read_text()
    assert written == [tmp_path / "performance.md", tmp_path / report.FIGURE]
    assert f"]({report.FIGURE})" in page
    assert (tmp_path / report.FIGURE).stat().st_size > 1000
    assert "| pool | 7 | 0.80 | 1.00 |" in page


def test_the_docs_writer_keeps_what_follows_the_marker(tmp_path: Path) -> None:
    notes = f"{report.KEPT_MARKER}\n\n## Layout defaults\n\nmeasured by hand\n"
    (tmp_path / "performance.md").write_text("# old tables\n\n" + notes)
    report.write_docs(result(lockstep=True), tmp_path)
    page = (tmp_path / "performance.md").read_text()
    assert "# old tables" not in page
    assert page.endswith(notes)
    assert "| pool | 7 | 0.80 | 1.00 |" in page
    assert report.QUICK_NOTE not in page  # a full run
    quick = result(lockstep=True)
    quick["options"] = {**quick.get("options", {}), "quick": True}
    assert report.QUICK_NOTE in report.render_markdown(quick)

def test_lockstep_runs_stop_growing_once_a_layout_falls_below_the_give_up_factor(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    factors = {7: 0.9, 49: 0.01, 100: 0.5}
    calls: list[tuple[str, int]] = []

    def fake_run(root: Path, mission: Path, bag_dir: Path, layout: str, duration: float,
                 **kwargs: Any) -> suite.RunOutcome:
        quads = int(mission.stem)
        calls.append((layout, quads))
        return suite.RunOutcome(None, 0, None, 0.0, None,  # type: ignore[arg-type]
                                {"real_time_factor": factors[quads]})

    monkeypatch.setattr(suite, "offers_lockstep", lambda root: True)
    monkeypatch.setattr(suite, "mission_for", lambda root, quads, work: Path(f"{quads}.yaml"))
    monkeypatch.setattr(suite, "run_mission", fake_run)
    options = suite.Options(layouts=("per-node", "pool"), lockstep_sizes=(7, 49, 100),
                            max_processes=40)
    section = suite.lockstep_section(tmp_path, options, tmp_path, 2, lambda line: None,
                                     until=float("inf"))
    assert calls == [("per-node", 7), ("pool", 7), ("pool", 49)]
    rows = {(r["layout"], r["quads"]): r for r in section["rows"]}
    assert rows["per-node", 49]["reason"] == "106 processes > 40"  # 1 + 7 + 2 x 49
    assert rows["pool", 49]["ratio"] == pytest.approx(0.01 / 0.9)
    assert rows["pool", 100]["reason"].startswith("49 quadcopters already at real-time factor")


def test_without_clock_the_lockstep_section_is_not_available(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setattr(suite, "offers_lockstep", lambda root: False)
    section = suite.lockstep_section(tmp_path, suite.Options(), tmp_path, 2, lambda line: None,
                                     until=float("inf"))
    assert section["available"] is False
    assert report.NOT_AVAILABLE in report.render_text({**result(), "lockstep": section})
