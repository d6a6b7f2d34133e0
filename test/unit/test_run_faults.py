"""Which process a kill acts on in each layout, which quadcopters a run has lost, how a
process restarts, and how link cuts reach the nodes."""

from __future__ import annotations

from pathlib import Path

import pytest

from qf_bringup.fault_injection import REAPPLY_PERIOD, REAPPLY_TRIES
from qf_bringup.run import Run
from qf_bringup.supervisor import hosted, prepare_restart
from qf_core.node_kinds import NodeKind
from qf_mission import Fault, FaultKind, load_mission, parse_live_fault
from qf_mission.fault_events import FaultEdge, FaultEvent, FaultSchedule, fault_events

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


class FakeMonitor:
    """What the fault injection asks of the monitor to cut links: parameters set."""

    def __init__(self, refusals: int = 0) -> None:
        self.calls: list[tuple[str, str, list[int]]] = []
        self.refusals = refusals  # this many calls are refused, then every one is taken

    def set_parameter(self, node: str, name: str, values: list[int]) -> str:
        self.calls.append((node, name, values))
        if len(self.calls) <= self.refusals:
            return f"{node}: refused"
        return ""


class Running:
    """A process's Popen that has not exited."""

    returncode = None

    def poll(self) -> None:
        return None


def test_an_uplink_cut_goes_to_every_running_station_and_is_lifted_at_its_end(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    r = run(tmp_path, "per-node")
    r.process(NodeKind.GROUND_STATION, 1).popen = Running()  # type: ignore[assignment]
    cut = Fault(3.0, FaultKind.CUT_UPLINK, agent=2, duration=2.0)
    r.faults.pending = FaultSchedule(fault_events([cut]))
    monitor = FakeMonitor()
    r.faults.apply_due(monitor, 3.5)  # type: ignore[arg-type]
    assert r.faults.cut_uplinks == {2} and len(r.faults.pending) == 1
    r.faults.apply_due(monitor, 5.0)  # type: ignore[arg-type]
    assert r.faults.cut_uplinks == set() and len(r.faults.pending) == 0
    assert monitor.calls == [("/formation1/ground_station", "cut_uplinks", [2]),
                             ("/formation1/ground_station", "cut_uplinks", [0])]
    assert capsys.readouterr().out.splitlines() == [
        "[fault t=   3.5 s] cut_uplink begin: uplink ground station -> quad2",
        "[fault t=   5.0 s] cut_uplink end: uplink ground station -> quad2"]


def test_a_restarted_station_is_handed_the_cuts_again_until_it_takes_them_or_tries_run_out(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    r = run(tmp_path, "per-node")
    r.process(NodeKind.GROUND_STATION, 1).popen = Running()  # type: ignore[assignment]
    restart = Fault(10.0, FaultKind.RESTART_STATION, formation=1)
    r.faults.cut_uplinks = {2}
    r.faults.pending = FaultSchedule([FaultEvent(12.0, FaultEdge.REAPPLY, restart)])
    taken_third_time = FakeMonitor(refusals=2)
    for now in (12.0, 14.0, 16.0, 18.0):
        r.faults.apply_due(taken_third_time, now)  # type: ignore[arg-type]
    assert len(taken_third_time.calls) == 3 and len(r.faults.pending) == 0
    assert capsys.readouterr().out.splitlines() == [
        "[fault t=  12.0 s] restart_station reapply: /formation1/ground_station: refused",
        "[fault t=  14.0 s] restart_station reapply:1: /formation1/ground_station: refused"]
    r.faults.pending = FaultSchedule([FaultEvent(12.0, FaultEdge.REAPPLY, restart)])
    never = FakeMonitor(refusals=1000)
    for k in range(2 * REAPPLY_TRIES):
        r.faults.apply_due(never, 12.0 + k * REAPPLY_PERIOD)  # type: ignore[arg-type]
    assert len(never.calls) == REAPPLY_TRIES + 1 and len(r.faults.pending) == 0
