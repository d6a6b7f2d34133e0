"""tools/analyze_bag.py on a synthetic run: every file written, metrics.json complete.

The run follows a mission file (copied into the bag folder as ``run_mission.py``
does) with both formations and every phase (join, track, sweep, hover), and a
scripted failover: quad2 on a relay, station 1 silent while station 2 covers
formation 1. Agents follow their slots through a first-order lag (servo 0.5 s,
model following 1.5 s), at rates far below a real run's to stay fast.
"""

from __future__ import annotations

import json
import math
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

TOOLS = Path(__file__).resolve().parents[2] / "tools"
if str(TOOLS) not in sys.path:  # the tools' helpers live beside the scripts, not in src/
    sys.path.insert(0, str(TOOLS))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import analyze_bag  # noqa: E402
from test_metrics import SyntheticBag  # noqa: E402

from qf_ground_station.planner.mission import load_mission  # noqa: E402
from qf_ground_station.planner.virtual_leader import VirtualLeaderTrajectory  # noqa: E402

MISSION_TEXT = """\
mission:
  name: synthetic_all_phases
  min_separation: 5.0
  min_altitude_separation: 8.0
  footprint_margin: 5.0
formations:
  - id: 1
    scheme: servo
    mass: 2.0
    agents:
      - {id: 1, offset: [-10, 0, 0], initial_position: [-14, 63, 0]}
      - {id: 2, offset: [20, -20, 0], initial_position: [16, 45, 0]}
      - {id: 3, offset: [20, 20, 0], initial_position: [25, 77, 0]}
    relay_graph: {1: [2, 3], 2: [1, 3], 3: [1, 2]}
    plan:
      start: [0, 60, 10]
      yaw: 0.0
      legs:
        - {phase: join, duration: 8}
        - {phase: track, to: [20, 60, 12], speed: 2.0}
        - {phase: hover, duration: 8}
  - id: 2
    scheme: model_following
    mass: 3.0
    agents:
      - {id: 4, offset: [-50, 20, 0], initial_position: [-44, 26, 0]}
      - {id: 5, offset: [30, 20, 0], initial_position: [36, 14, 0]}
      - {id: 6, offset: [-30, -20, 0], initial_position: [-34, -26, 0]}
      - {id: 7, offset: [50, -20, 0], initial_position: [45, -14, 0]}
    plan:
      start: [0, 0, 10]
      yaw: 0.0
      legs:
        - {phase: join, duration: 8}
        - {phase: track, to: [10, 0, 10], speed: 2.0}
        - {phase: sweep, to: [25, 0, 10], speed: 2.0, amplitude: 3.0, period: 15.0}
        - {phase: hover, duration: 6}
"""
OFFSET = 2.0  # bag time of mission time 0 [s]
SETTLE = 3.0  # recorded after the plan [s]
LAG = {"servo": 0.5, "model_following": 1.5}  # first-order lag of the synthetic agents [s]
GAIN = 2.0  # synthetic control: U = GAIN * (slot - position) on (z, -, x, y)
RELAY_WINDOW = (12.0, 16.0)  # quad2 on relay:quad1 [mission s]
STATION1_SILENT = (20.0, 26.0)  # station 1 sends nothing [mission s]
COVER_WINDOW = (22.0, 27.0)  # station 2 covers formation 1 [mission s]
RESUME_AFTER = 0.2  # station 1 resumes this long after station 2 hands back [s]


def build_plan_run(path: Path, mission_file: Path, *, odom_hz: float = 20.0, control_hz: float = 20.0,
                   status_hz: float = 10.0, uplink_hz: float = 10.0, relay_hz: float = 0.0,
                   failover: bool = True) -> Path:
    """A run that flies ``mission_file`` (see the module docstring); returns the bag folder."""
    mission = load_mission(mission_file)
    end = mission.duration + SETTLE
    b = SyntheticBag()
    s1, s2 = "formation1/ground_station", "formation2/ground_station"

    def station_of(formation: int, tau: float) -> str | None:
        if formation == 2 or not failover:
            return f"formation{formation}/ground_station"
        if STATION1_SILENT[0] <= tau < COVER_WINDOW[0]:
            return None
        if COVER_WINDOW[0] <= tau < COVER_WINDOW[1]:
            return s2
        return s1

    trajectories = {f.id: VirtualLeaderTrajectory(f) for f in mission.formations}
    for tau in np.arange(-OFFSET, end, 0.1):
        mt = max(float(tau), 0.0)
        for f in mission.formation_ids:
            vl = trajectories[f].sample(mt)
            phase = "waiting" if tau < 0 else vl.phase
            covering = [f]
            if f == 1 and failover and STATION1_SILENT[0] <= tau < STATION1_SILENT[1]:
                continue
            if f == 1 and failover and STATION1_SILENT[1] <= tau < COVER_WINDOW[1] + RESUME_AFTER:
                covering = []
            if f == 2 and failover and COVER_WINDOW[0] <= tau < COVER_WINDOW[1]:
                covering = [1, 2]
            b.heartbeat(f, float(tau) + OFFSET, covering=covering, phase=phase, mission_time=mt,
                        altitude=float(vl.position[2]))

    for formation in mission.formations:
        traj = trajectories[formation.id]
        lag = LAG[formation.scheme]
        t_odom = np.arange(-OFFSET + 0.5, end, 1.0 / odom_hz)
        vl = traj.sample_many(np.maximum(t_odom, 0.0))
        t_up = np.arange(0.0, end, 1.0 / uplink_hz)
        vl_up = traj.sample_many(t_up)
        phases = [traj.sample(float(t)).phase for t in t_up]
        for tau, p in zip(t_up, vl_up):
            b.leader(formation.id, float(tau) + OFFSET, p)
        for agent in formation.agents:
            offset = np.asarray(agent.offset)
            slot = vl + offset
            position = np.empty_like(slot)
            reference = np.empty_like(slot)
            p = np.asarray(agent.initial_position, dtype=float)
            r = p.copy()
            dt = 1.0 / odom_hz
            for k, tau in enumerate(t_odom):
                if tau >= 0:
                    target = slot[k]
                    r = r + (target - r) * (1 - math.exp(-dt / lag))
                    p = p + ((r if formation.scheme == "model_following" else target) - p) * (1 - math.exp(-dt / lag))
                position[k], reference[k] = p, r
                b.odom(formation.id, agent.id, float(tau) + OFFSET, p, delay=0.003)
            for seq, (tau, v, phase) in enumerate(zip(t_up, vl_up, phases)):
                station = station_of(formation.id, float(tau))
                if station is not None and not (failover and agent.id == 2
                                                and RELAY_WINDOW[0] <= tau < RELAY_WINDOW[1]):
                    b.uplink(formation.id, agent.id, float(tau) + OFFSET, mission_time=float(tau), phase=phase,
                             position=v, station=station, seq=seq, delay=0.002)
            if relay_hz:
                for tau in np.arange(0.0, end, 1.0 / relay_hz):
                    b.add(f"/formation{formation.id}/quad{agent.id}/relay", "qf_interfaces/msg/CommandRelay",
                          float(tau) + OFFSET + 0.004, b.types["qf_interfaces/msg/CommandRelay"](
                              header=b.header(float(tau) + OFFSET), relayed_by=agent.id,
                              relayer_position=b.point((0, 0, 0)),
                              command=b.types["qf_interfaces/msg/VirtualLeaderCommand"](
                                  header=b.header(float(tau) + OFFSET), formation=formation.id, station=s1, seq=0,
                                  phase="track", mission_time=float(tau), position=b.point((0, 0, 0)), yaw=0.0)))
            for tau in np.arange(0.0, end, 1.0 / control_hz):
                k = min(int(np.searchsorted(t_odom, tau)), len(t_odom) - 1)
                e = slot[k] - position[k]
                b.control(formation.id, agent.id, float(tau) + OFFSET + 0.001,
                          (GAIN * e[2], 0.0, GAIN * e[0], GAIN * e[1]))
            for tau in np.arange(-1.0, end, 1.0 / status_hz):
                k = min(int(np.searchsorted(t_odom, tau)), len(t_odom) - 1)
                mt = max(float(tau), 0.0)
                station = station_of(formation.id, float(tau))
                source = "ground_station"
                if tau < 0:
                    source, station = "none", ""
                elif failover and agent.id == 2 and RELAY_WINDOW[0] <= tau < RELAY_WINDOW[1]:
                    source = "relay:quad1"
                elif station is None:
                    source, station = "none", ""
                b.status(formation.id, agent.id, float(tau) + OFFSET, scheme=formation.scheme, source=source,
                         mode="waiting" if tau < 0 else "tracking" if source != "none" else "holding",
                         station=station or "", phase=traj.sample(mt).phase if source != "none" else "",
                         command_age=0.02 if source != "none" else math.nan, commanded=slot[k],
                         position=position[k], reference=reference[k])
    b.write(path)
    shutil.copyfile(mission_file, path / "mission.yaml")
    return path


@pytest.fixture(scope="module")
def analysed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int]:
    root = tmp_path_factory.mktemp("analyse")
    mission_file = root / "synthetic.yaml"
    mission_file.write_text(MISSION_TEXT)
    bag = build_plan_run(root / "run", mission_file)
    return bag, analyze_bag.main([str(bag)])


EXPECTED_FILES = [
    "report.md", "metrics.json", "fig08_control_effort.png", "fig09_tracking.png", "fig10_joining.png",
    "fig11_trajectories_3d.png", "fig12_sweep.png", "fig13_hover.png", "fig14_same_trajectory.png",
    "fig_failover_timeline.png",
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
    assert set(m) >= {"schema", "bag", "mission", "duration_s", "topics", "formations", "step_response",
                      "formation_error", "control_effort", "min_distance", "altitude_separation", "failover"}
    assert m["mission"] == "synthetic_all_phases"
    assert set(m["formations"]) == {"1", "2"}
    assert m["formations"]["2"]["legs_from"] == "mission"
    assert [leg["phase"] for leg in m["formations"]["2"]["legs"]] == ["join", "track", "sweep", "hover"]
    assert set(m["step_response"][0]) >= {"agent", "scheme", "leg", "phase", "axis", "rise_time_s",
                                          "overshoot_pct", "settling_time_s"}
    assert {r["scheme"] for r in m["step_response"]} == {"servo", "model_following"}
    assert not any(r["phase"] == "sweep" for r in m["step_response"])
    assert set(m["control_effort"]["per_scheme"]) == {"servo", "model_following"}
    assert m["formation_error"]["per_formation"] and m["min_distance"]["agents"]
    assert m["altitude_separation"]["formations"] == [1, 2]
    assert m["altitude_separation"]["required_m"] == 8.0
    assert "while_overlapping" in m["altitude_separation"]  # null: this mission keeps the formations apart
    fo = m["failover"]
    assert fo["any"] is True
    assert any(s["agent"] == 2 and s["to_source"] == "relay:quad1" for s in fo["source_switches"])
    assert [c["kind"] for c in fo["station_changes"] if c["kind"] != "start"] == [
        "takeover", "suspend", "handback", "resume"]


def test_a_run_without_sweep_or_failover_skips_those_figures(tmp_path: Path) -> None:
    mission_file = tmp_path / "no_sweep.yaml"
    text = MISSION_TEXT.replace(
        "        - {phase: sweep, to: [25, 0, 10], speed: 2.0, amplitude: 3.0, period: 15.0}\n", "")
    mission_file.write_text(text)
    bag = build_plan_run(tmp_path / "run", mission_file, failover=False, odom_hz=10.0, control_hz=10.0)
    out = tmp_path / "out"
    assert analyze_bag.main([str(bag), "--out", str(out)]) == 0
    assert not (out / "fig12_sweep.png").exists()
    assert not (out / "fig_failover_timeline.png").exists()
    report = (out / "report.md").read_text()
    assert "`fig12_sweep.png`" in report and "no sweep phase" in report
    assert "no command-source change or station takeover" in report


def test_bad_input_exits_2_with_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert analyze_bag.main([str(tmp_path / "missing")]) == 2
    assert "no such folder" in capsys.readouterr().err
    assert analyze_bag.main([str(tmp_path)]) == 2
    assert "not a rosbag2 bag" in capsys.readouterr().err
    (tmp_path / "file").write_text("x")
    assert analyze_bag.main([str(tmp_path / "file")]) == 2
    assert "found a file" in capsys.readouterr().err
