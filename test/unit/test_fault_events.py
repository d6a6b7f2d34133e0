"""A mission's faults as events, and the schedule that hands them out when due."""

from __future__ import annotations

from qf_mission.fault_events import FaultEdge, FaultEvent, FaultSchedule, fault_events
from qf_mission.model import Fault, FaultKind


def test_a_timed_cut_ends_and_a_kill_with_restart_after_restarts() -> None:
    uplink = Fault(4.0, FaultKind.CUT_UPLINK, agent=2, duration=3.0)
    relay = Fault(5.0, FaultKind.CUT_RELAY, from_agent=1, to_agent=2, duration=1.5)
    kill = Fault(6.0, FaultKind.KILL, agent=1, target="agent", restart_after=4.0)
    events = fault_events([uplink, relay, kill])
    assert [(e.time, e.edge, e.fault) for e in events] == [
        (4.0, FaultEdge.BEGIN, uplink), (7.0, FaultEdge.END, uplink),
        (5.0, FaultEdge.BEGIN, relay), (6.5, FaultEdge.END, relay),
        (6.0, FaultEdge.BEGIN, kill), (10.0, FaultEdge.RESTART, kill)]


def test_a_cut_to_the_end_a_kill_for_good_and_station_faults_only_begin() -> None:
    faults = [Fault(1.0, FaultKind.CUT_UPLINK, agent=1),
              Fault(2.0, FaultKind.KILL, agent=3, target="plant"),
              Fault(3.0, FaultKind.STOP_STATION, formation=1),
              Fault(9.0, FaultKind.RESTART_STATION, formation=1)]
    events = fault_events(faults)
    assert [(e.time, e.edge) for e in events] == [
        (1.0, FaultEdge.BEGIN), (2.0, FaultEdge.BEGIN), (3.0, FaultEdge.BEGIN),
        (9.0, FaultEdge.BEGIN)]


def test_the_schedule_hands_out_due_events_earliest_first_and_ties_in_push_order() -> None:
    schedule = FaultSchedule([FaultEvent(5.0, FaultEdge.BEGIN, "a"),
                              FaultEvent(2.0, FaultEdge.BEGIN, "b"),
                              FaultEvent(5.0, FaultEdge.END, "c")])
    schedule.push(FaultEvent(5.0, FaultEdge.RESTART, "d"))
    schedule.push(FaultEvent(1.0, FaultEdge.REAPPLY, "e"))
    assert [e.fault for e in schedule] == ["e", "b", "a", "c", "d"] and len(schedule) == 5
    assert schedule.pop_due(0.5) is None  # nothing due yet: nothing taken
    due = []
    while (event := schedule.pop_due(5.0)) is not None:
        due.append(event.fault)
    assert due == ["e", "b", "a", "c", "d"] and len(schedule) == 0


def test_a_reapply_is_labelled_with_its_try_after_the_first() -> None:
    fault = Fault(0.0, FaultKind.RESTART_STATION, formation=2)
    assert FaultEvent(2.0, FaultEdge.REAPPLY, fault).label == "reapply"
    assert FaultEvent(4.0, FaultEdge.REAPPLY, fault, attempt=3).label == "reapply:3"
    assert FaultEvent(4.0, FaultEdge.BEGIN, fault).label == "begin"
