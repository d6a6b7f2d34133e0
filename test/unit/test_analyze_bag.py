"""tools/analyze_bag.py on a synthetic run: every file written, metrics.json complete.

The run (:func:`synthetic_runs.build_plan_run`) follows a mission file (copied into
the bag folder as ``run_mission.py`` does) with both formations and every phase
(join, track, sweep, hover), and a scripted failover: quad2 on a relay, station 1
silent while station 2 covers formation 1.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from synthetic_runs import MISSION_TEXT, build_plan_run, tool

analyze_bag = tool("analyze_bag")


@pytest.fixture(scope="module")
def analysed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int]:
    root = tmp_path_factory.mktemp("analyse")
    mission_file = root / "synthetic.yaml"
    mission_file.write_text(MISSION_TEXT)
    bag = build_plan_run(root / "run", mission_file)
    return bag, analyze_bag.main([str(bag)])


EXPECTED_FILES = [
    "report.md", "metrics.json", "fig08_control_effort.png", "fig09_tracking.png",
    "fig10_joining.png", "fig11_trajectories_3d.png", "fig12_sweep.png", "fig13_hover.png",
    "fig14_same_trajectory.png", "fig_failover_timeline.png",
]


def test_analysis_writes_every_file(analysed: tuple[Path, int]) -> None:
    bag, code = analysed
    assert code == 0
    for name in EXPECTED_FILES:
        path = bag / "analysis" / name
        assert path.is_file() and path.stat().st_size > 0, name
    report = (bag / "analysis" / "report.md").read_text()
    for name in EXPECTED_FILES[2:]:
        assert f"]({name})" in report, f"{name} not embedded"
    assert "Skipped:" not in report


def test_metrics_json_has_the_expected_keys(analysed: tuple[Path, int]) -> None:
    bag, _ = analysed
    m = json.loads((bag / "analysis" / "metrics.json").read_text())
    assert set(m) >= {"schema", "bag", "mission", "duration_s", "topics", "formations",
                      "step_response", "formation_error", "control_effort", "min_distance",
                      "altitude_separation", "failover"}
    assert m["mission"] == "synthetic_all_phases"
    assert set(m["formations"]) == {"1", "2"}
    assert m["formations"]["2"]["legs_from"] == "mission"
    assert [leg["phase"] for leg in m["formations"]["2"]["legs"]] == ["join", "track", "sweep",
                                                                      "hover"]
    assert set(m["step_response"][0]) >= {"agent", "scheme", "leg", "phase", "axis", "rise_time_s",
                                          "overshoot_pct", "settling_time_s"}
    assert {r["scheme"] for r in m["step_response"]} == {"servo", "model_following"}
    assert not any(r["phase"] == "sweep" for r in m["step_response"])
    assert set(m["control_effort"]["per_scheme"]) == {"servo", "model_following"}
    assert m["formation_error"]["per_formation"] and m["min_distance"]["agents"]
    assert m["altitude_separation"]["formations"] == [1, 2]
    assert m["altitude_separation"]["required_m"] == 8.0
    # null: this mission keeps the formations apart
    assert "while_overlapping" in m["altitude_separation"]
    fo = m["failover"]
    assert fo["any"] is True
    assert any(s["agent"] == 2 and s["to_source"] == "relay:quad1"
               for s in fo["source_switches"])
    assert [c["kind"] for c in fo["station_changes"] if c["kind"] != "start"] == [
        "takeover", "suspend", "handback", "resume"]


def test_a_run_without_sweep_or_failover_skips_those_figures(tmp_path: Path) -> None:
    mission_file = tmp_path / "no_sweep.yaml"
    sweep = "        - {phase: sweep, to: [25, 0, 10], speed: 2.0, amplitude: 3.0, period: 15.0}\n"
    assert sweep in MISSION_TEXT
    text = MISSION_TEXT.replace(sweep, "")
    mission_file.write_text(text)
    bag = build_plan_run(tmp_path / "run", mission_file, failover=False, odom_hz=10.0,
                         control_hz=10.0)
    out = tmp_path / "out"
    assert analyze_bag.main([str(bag), "--out", str(out)]) == 0
    assert not (out / "fig12_sweep.png").exists()
    assert not (out / "fig_failover_timeline.png").exists()
    report = (out / "report.md").read_text()
    assert "`fig12_sweep.png`" in report and "no sweep phase" in report
    assert "no command-source change or station takeover" in report


def test_bad_input_exits_2_with_a_clear_error(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    assert analyze_bag.main([str(tmp_path / "missing")]) == 2
    assert "no such folder" in capsys.readouterr().err
    assert analyze_bag.main([str(tmp_path)]) == 2
    assert "not a rosbag2 bag" in capsys.readouterr().err
    (tmp_path / "file").write_text("x")
    assert analyze_bag.main([str(tmp_path / "file")]) == 2
    assert "found a file" in capsys.readouterr().err
