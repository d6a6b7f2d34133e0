"""Which process a kill acts on in each layout, which quadcopters a run has lost, and how
a process restarts."""

from __future__ import annotations

from pathlib import Path

from qf_bringup.run import Run
from qf_bringup.supervisor import hosted, prepare_restart
from qf_mission import load_mission, parse_live_fault
from qf_mission.fault_events import FaultEdge, FaultSchedule

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "missions" / "test_crashes.yaml"


def run(tmp_path: Path, layout: str) -> Run:
    return Run(load_mission(MISSION), MISSION, tmp_path / "bag", 1, layout)


def test_in_a_composed_layout_a_kill_takes_every_node_of_the_process(tmp_path: Path) -> None:
    composed = run(tmp_path, "per-formation")
    fault = parse_live_fault({"kind": "kill", "target": "agent", "agent": 1}, composed.mission)
    target = composed.faults.fault_process(fault)
    assert target.label == "container_formation1"
    assert hosted(target) == (
        " with every node it hosts: /formation1/quad1/plant, /formation1/quad1/agent, "
        "/formation1/quad2/plant, /formation1/quad2/agent, /formation1/quad3/plant, "
        "/formation1/quad3/agent")
    alone = run(tmp_path / "b", "per-node")
    target = alone.faults.fault_process(fault)
    assert target.label == "/formation1/quad1/agent" and hosted(target) == ""
    recorder = parse_live_fault({"kind": "kill", "target": "recorder"}, alone.mission)
    assert alone.faults.fault_process(recorder).label == "/recorder"


def test_a_quadcopter_is_lost_when_its_node_is_killed_with_no_restart_to_come(
        tmp_path: Path) -> None:
    r = run(tmp_path, "per-node")
    # the mission's faults: quad1's agent comes back, quad3's plant does not
    assert [(e.time, e.edge) for e in r.faults.pending] == [
        (8.0, FaultEdge.BEGIN), (11.0, FaultEdge.BEGIN), (12.0, FaultEdge.RESTART),
        (16.0, FaultEdge.BEGIN), (22.0, FaultEdge.RESTART), (25.0, FaultEdge.BEGIN)]
    r.supervisor.crashes.on_kill("/formation1/quad1/agent")
    r.supervisor.crashes.on_kill("/formation1/quad3/plant")
    assert r.lost_quads == {3}  # quad1's restart is still pending
    r.faults.pending = FaultSchedule(e for e in r.faults.pending if e.edge != FaultEdge.RESTART)
    assert r.lost_quads == {1, 3}


def test_a_restarted_recorder_appends_and_a_restarted_plant_starts_where_it_was_seen(
        tmp_path: Path) -> None:
    from geometry_msgs.msg import Point

    from qf_bringup.monitor import Seen
    from qf_interfaces.msg import AgentStatus

    r = run(tmp_path, "per-quadcopter")
    recorder = r.process("recorder")
    assert "append" not in recorder.nodes[0].parameters
    prepare_restart(recorder, {})
    assert recorder.nodes[0].parameters["append"] is True
    quad = r.process("plant", 1, 2)
    plant = next(n for n in quad.nodes if n.kind == "plant")
    prepare_restart(quad, {2: Seen(AgentStatus(position=Point(x=float("nan"))), 0.0)})
    assert plant.parameters["initial_position"] == [16.0, -15.0, 0.0]  # no position: start
    prepare_restart(quad, {2: Seen(AgentStatus(position=Point(x=3.0, y=4.0, z=9.5)), 0.0)})
    assert plant.parameters["initial_position"] == [3.0, 4.0, 9.5]


def test_qf_fault_kill_refuses_a_target_without_its_number_before_touching_ros() -> None:
    import subprocess
    import sys

    for args, expected in ((["kill", "station"], "kill station: expected its formation number"),
                           (["kill", "recorder", "2"], "kill recorder: takes no number")):
        result = subprocess.run([sys.executable, str(ROOT / "tools" / "qf_fault.py"), *args],
                                capture_output=True, text=True, timeout=60)
        assert result.returncode == 2 and expected in result.stderr, result.stderr
