"""Behaviour of the station's pure cores: the start gate, the other formation's report."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from qf_core.vocabulary import Phase, StationPhase
from qf_ground_station.coordination import (
    GateDecision,
    PeerReport,
    StartGate,
    StationCore,
    StationPeriod,
    StationReport,
    apply_decision,
    make_arbiter,
    other_formation_report,
)
from qf_ground_station.formation_changes import ReshapeRequest
from qf_ground_station.settings import StationSettings
from qf_ground_station.standby import (
    Decision,
    OwnState,
    PeerStatus,
    Transition,
    TransitionKind,
)
from qf_mission import load_mission

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "missions" / "test_two_formations.yaml"


def peer(phase: str, mission_time: float = 0.0, received_at: float = 0.0,
         covering: tuple[int, ...] = (2,), altitude: float = 6.0) -> PeerReport:
    report = StationReport("formation2/ground_station", 2, covering,
                           tuple(mission_time for _ in covering),
                           tuple(altitude for _ in covering), phase, mission_time, altitude,
                           False, "")
    return PeerReport(report, received_at)


def gate(has_peer: bool = True) -> StartGate:
    return StartGate((1, 2, 3), has_peer=has_peer, agent_wait_timeout=60.0,
                     peer_start_wait=5.0, created=0.0)


# -- start gate -------------------------------------------------------------------------

def test_the_gate_waits_for_every_agent_and_names_the_missing_ones() -> None:
    g = gate(has_peer=False)
    g.on_agent(2)
    decision = g.decide(1.0, None)
    assert decision.start_at is None and decision.note == "waiting for agents [1, 3]"
    assert not g.ready
    g.on_agent(1)
    g.on_agent(3)
    assert g.decide(2.0, None).start_at == 0.0
    assert g.ready


def test_after_the_agent_wait_the_gate_opens_without_the_silent_agents_once() -> None:
    g = gate(has_peer=False)
    g.on_agent(1)
    opened = g.decide(60.0, None)
    assert opened.start_at == 0.0 and opened.started_without == (2, 3)
    assert g.decide(60.1, None).started_without == ()


def test_a_ready_station_waits_for_a_silent_peer_up_to_the_peer_start_wait() -> None:
    g = gate()
    for agent in (1, 2, 3):
        g.on_agent(agent)
    waiting = g.decide(10.0, None)
    assert waiting.start_at is None and waiting.note == "ready, waiting for the peer station"
    assert g.decide(14.9, None).start_at is None
    assert g.decide(15.0, None).start_at == 0.0


def test_a_waiting_peer_is_waited_for_and_a_ready_one_starts_both_at_zero() -> None:
    g = gate()
    for agent in (1, 2, 3):
        g.on_agent(agent)
    waiting = g.decide(1.0, peer(StationPhase.WAITING))
    assert waiting.start_at is None and waiting.note == "ready, waiting for the peer's agents"
    assert g.decide(1.1, peer(StationPhase.READY)).start_at == 0.0
    assert g.decide(1.2, peer(StationPhase.STANDBY)).start_at == 0.0
    assert g.decide(6.0, peer(StationPhase.WAITING)).start_at == 0.0


def test_a_peer_that_flies_already_is_joined_on_its_mission_clock() -> None:
    g = gate()
    for agent in (1, 2, 3):
        g.on_agent(agent)
    decision = g.decide(20.0, peer(Phase.TRACK, mission_time=17.0, received_at=19.75))
    assert decision.start_at == pytest.approx(17.25)


def test_the_discovery_grace_is_at_least_the_heartbeat_timeout() -> None:
    assert make_arbiter(1, 0, 0.5, 3.5, 3.0) is None
    arbiter = make_arbiter(1, 2, 0.5, 3.5, 0.1)
    assert arbiter is not None
    assert arbiter.update(0.0).commands == () and arbiter.update(0.4).commands == ()
    assert arbiter.update(0.5).commands == (1,)


# -- the other formation's report -------------------------------------------------------

def core(formation: int = 1, peer_formation: int = 2) -> StationCore:
    settings = dataclasses.replace(StationSettings(), mission_file=str(MISSION),
                                   formation=formation, peer_formation=peer_formation)
    return StationCore(load_mission(MISSION), settings, 0.0)


def test_without_a_peer_report_the_other_formation_is_unknown() -> None:
    c = core()
    assert other_formation_report(1, (1, 2), c.commanders, (1,), None, 0.0) == (None, None)


def test_the_peer_report_gives_altitude_and_the_planned_footprint_at_its_age() -> None:
    c = core()
    report = peer(Phase.TRACK, mission_time=10.0, received_at=4.0, altitude=5.5)
    altitude, footprint = other_formation_report(1, (1, 2), c.commanders, (1,), report, 6.0)
    assert altitude == 5.5
    assert footprint == c.commanders[2].planned_footprint(12.0)


def test_a_formation_this_station_commands_is_reported_from_its_own_command() -> None:
    c = core()
    covering = c.commanders[2]
    covering.start(0.0, 20.0)
    last = covering.command(0.0, None, None)
    report = peer(Phase.TRACK, altitude=99.0)
    altitude, footprint = other_formation_report(1, (1, 2), c.commanders, (1, 2), report, 1.0)
    assert altitude == pytest.approx(float(last.position[2]))
    assert footprint == covering.footprint(last.position)


def test_a_station_alone_in_its_mission_has_no_other_formation() -> None:
    c = core(peer_formation=0)
    assert c.peer == 0 and list(c.commanders) == [1]
    assert other_formation_report(1, (1,), c.commanders, (1,), None, 0.0) == (None, None)


# -- the station core -------------------------------------------------------------------

def test_a_station_without_peer_starts_when_its_agents_report_and_then_commands() -> None:
    c = core(peer_formation=0)
    first = c.period(0.0)
    assert first.gate is not None and first.gate.start_at is None and first.commands == ()
    assert c.heartbeat("formation1/ground_station", 0.0).phase == "waiting"
    for agent in (1, 2, 3):
        c.on_agent(agent, 1, (0.0, 0.0, 0.0), 0.0)
    started = c.period(0.05)
    assert started.gate is not None and started.gate.start_at == 0.0
    ((formation, plan, seq),) = started.commands
    assert (formation, seq, plan.phase) == (1, 1, "join")
    assert c.note == "mission started at mission time 0.00 s"
    beat = c.heartbeat("formation1/ground_station", 0.05)
    assert beat.covering == (1,) and beat.phase == "join"
    assert c.period(0.1).commands[0][2] == 2


def test_a_station_refuses_statuses_of_other_quadcopters_and_absurd_positions() -> None:
    c = core(peer_formation=0)
    assert "quad5 of formation 2" in (c.on_agent(5, 2, (0.0, 0.0, 0.0), 0.0) or "")
    assert "quad7 of formation 1" in (c.on_agent(7, 1, (0.0, 0.0, 0.0), 0.0) or "")  # not its own
    assert "formation 2" in (c.on_agent(1, 2, (0.0, 0.0, 0.0), 0.0) or "")  # own quad, wrong claim
    assert "not finite" in (c.on_agent(1, 1, (math.inf, 0.0, 0.0), 0.0) or "")
    assert "beyond" in (c.on_agent(2, 1, (0.0, 1e9, 0.0), 0.0) or "")
    assert c.positions == {}
    # none of them counts as an agent up: the mission does not start on them
    assert c.period(0.0).gate.start_at is None  # type: ignore[union-attr]
    # NaN is an agent up without odometry yet: taken
    assert c.on_agent(3, 1, (math.nan, math.nan, math.nan), 0.0) is None


def test_a_station_listens_for_its_peer_for_the_discovery_grace_before_commanding() -> None:
    c = core()
    for agent in (1, 2, 3):
        c.on_agent(agent, 1, (0.0, 0.0, 0.0), 0.0)
    ready = peer(StationPhase.READY).report
    started_at, kinds = None, []
    for k in range(80):  # 20 Hz command periods, the peer's heartbeat at 10 Hz
        now = k * 0.05
        if k % 2 == 0:
            c.on_peer(PeerStatus("formation2/ground_station", 2, (2,), 0.0, (0.0,), 6.0, (6.0,),
                                 now), ready, now)
        period = c.period(now)
        kinds += [t.kind for t in period.transitions]
        if period.commands and started_at is None:
            started_at = now
    assert kinds == ["start"]
    assert started_at == pytest.approx(3.0)  # discovery_grace
    assert c.commanding == (1,) and c.note == "mission started at mission time 0.00 s"


def test_a_formation_missing_from_the_mission_is_refused() -> None:
    with pytest.raises(ValueError, match="formation 3 is not in"):
        core(formation=3)


def test_an_agent_silent_for_the_lost_timeout_is_reported_lost_until_heard_again() -> None:
    c = core(peer_formation=0)  # agent_lost_timeout: 1 s by default
    for agent in (1, 2, 3):
        c.on_agent(agent, 1, (0.0, 0.0, 0.0), 0.0)
    c.period(0.0)
    c.on_agent(1, 1, (0.0, 0.0, 0.0), 1.0)
    c.on_agent(3, 1, (0.0, 0.0, 0.0), 1.0)
    assert c.heartbeat("formation1/ground_station", 1.0).agents_lost == ()
    period = c.period(1.5)
    assert period.agent_lines == ("formation1: quad2 lost: no status for 1 s",)
    assert c.heartbeat("formation1/ground_station", 1.5).agents_lost == (2,)
    assert c.period(1.6).agent_lines == ()  # said once
    c.on_agent(2, 1, (0.0, 0.0, 0.0), 1.7)
    assert c.period(1.7).agent_lines == ("formation1: quad2 heard again",)
    assert c.heartbeat("formation1/ground_station", 1.7).agents_lost == ()


# -- reshapes and members ----------------------------------------------------------------

def flying(peer_formation: int = 0) -> StationCore:
    c = core(peer_formation=peer_formation)
    for agent in (1, 2, 3):
        c.on_agent(agent, 1, (0.0, 0.0, 0.0), 0.0)
    c.period(0.0)
    return c


def test_a_reshape_is_refused_before_the_mission_starts_and_flown_after() -> None:
    c = core(peer_formation=0)
    request = ReshapeRequest("triangle", (), 15.0, 4.0)
    refused = c.reconfigure(request, 0.0)
    assert not refused.accepted and "not commanded by this station" in refused.reason
    c = flying()
    assert c.reconfigure(request, 1.0).accepted
    plan = c.period(3.0).commands[0][1]  # half-way: the offsets are between the two
    assert plan.shape == "triangle" and plan.members == (1, 2, 3)
    done = c.period(5.0).commands[0][1].offsets
    assert done is not None
    sides = sorted(float(np.linalg.norm(done[i] - done[j])) for i, j in ((0, 1), (1, 2), (0, 2)))
    assert sides == pytest.approx([15.0] * 3)
    again = c.reconfigure(request, 3.0)
    assert not again.accepted  # one change at a time (the first runs until t = 5 s)


def test_a_reshape_that_swaps_two_slots_is_refused_and_the_shape_stays() -> None:
    c = flying()
    swapped = ((20.0, -20.0, 0.0), (-10.0, 0.0, 0.0), (20.0, 20.0, 0.0))
    check = c.reconfigure(ReshapeRequest("", swapped, 0.0, 6.0), 1.0)
    assert not check.accepted and check.agents == (1, 2)
    assert "quadcopters 1 and 2" in check.reason and "into the transition" in check.reason
    assert c.period(2.0).commands[0][1].shape == "mission"


def test_a_quadcopter_joins_on_its_join_leg_and_leaves_by_landing() -> None:
    c = flying()
    in_use = c.add_member(5, (0.0, 40.0, 0.0), (0.0, 40.0, 0.0), 1.0)
    assert not in_use.accepted and "quadcopter 5 is in use" in in_use.reason
    too_close = c.add_member(8, (-12.0, 0.0, 0.0), (-12.0, 0.0, 0.0), 1.0)
    assert not too_close.accepted and too_close.agents == (1, 8)
    joined = c.add_member(8, (0.0, 40.0, 0.0), (0.0, 40.0, 0.0), 1.0)
    assert joined.accepted, joined.reason
    plan = c.period(1.0).commands[0][1]
    assert plan.members == (1, 2, 3, 8) and plan.offsets is not None
    assert plan.offsets[3][2] == pytest.approx(-16.0)  # on the ground below its slot
    assert c.remove_member(8, 10.0).accepted  # during its join leg: it is aborted
    assert c.period(10.0).commands[0][1].members == (1, 2, 3)
    assert c.on_agent(8, 1, (0.0, 40.0, 0.0), 11.0) is None and c.on_landed(8)
    assert c.add_member(8, (0.0, 40.0, 0.0), (0.0, 40.0, 0.0), 11.0).accepted  # back in
    assert c.period(40.0).commands[0][1].offsets[3].tolist() == [0.0, 40.0, 0.0]  # type: ignore
    assert c.remove_member(8, 41.0).accepted
    assert c.period(41.0).commands[0][1].members == (1, 2, 3)
    assert c.recipients(1) == (1, 2, 3, 8)  # it still hears that it is released
    assert c.on_agent(8, 1, (0.0, 40.0, 10.0), 41.0) is None  # flying: not dropped
    assert c.on_agent(8, 1, (0.0, 40.0, 0.0), 42.0) is None and c.on_landed(8)
    assert c.recipients(1) == (1, 2, 3)


def test_a_standby_station_taking_over_keeps_the_peer_s_shape() -> None:
    c = core()
    table = ((0.0, 0.0, 0.0), (15.0, 0.0, 0.0), (0.0, 15.0, 0.0), (15.0, 15.0, 0.0))
    report = dataclasses.replace(peer(Phase.TRACK, 10.0).report, shape="grid",
                                 members=(4, 5, 6, 7), offsets=table)
    taken = apply_decision(
        Decision((1, 2), OwnState.ACTIVE, False, "",
                 (Transition(TransitionKind.TAKEOVER, 2, 0.0, 10.0, "peer silent"),)),
        c.commanders, 1, 0.0, PeerReport(report, 0.0))
    assert taken is not None
    assert c.commanders[2].slots.shape == "grid"
    assert c.commanders[2].slots.at(10.0).tolist() == [list(o) for o in table]


# -- the operator's hold and land --------------------------------------------------------

def test_a_hold_is_refused_before_the_start_and_then_holds_and_refuses_reshapes() -> None:
    c = core(peer_formation=0)
    refused = c.hold(0.0)
    assert not refused.accepted and "not commanded by this station" in refused.reason
    c = flying()
    moving = c.period(20.0).commands[0][1]
    held = c.hold(20.0)
    assert held.accepted and "held at" in held.reason, held.reason
    later = c.period(30.0).commands[0][1]
    assert later.phase == Phase.HOLD and later.position.tolist() == moving.position.tolist()
    assert c.hold(31.0).accepted  # held already: said so, still a success
    reshape = c.reconfigure(ReshapeRequest("triangle", (), 15.0, 4.0), 31.0)
    assert not reshape.accepted and "an operator's hold" in reshape.reason
    assert c.remove_member(3, 31.0).accepted  # one quadcopter may still land
    assert c.heartbeat("formation1/ground_station", 32.0).phase == Phase.HOLD


def test_the_land_order_lands_what_the_station_commands_and_starts_nothing_more() -> None:
    c = flying()
    assert "landing formations [1]" in c.land_all(5.0)
    assert c.period(6.0).commands[0][1].phase == Phase.LAND
    refused = c.hold(7.0)
    assert not refused.accepted and "in land already" in refused.reason
    waiting = core(peer_formation=0)
    for agent in (1, 2, 3):
        waiting.on_agent(agent, 1, (0.0, 0.0, 0.0), 0.0)
    assert "it will start none" in waiting.land_all(0.0)
    assert waiting.period(1.0).commands == () and not waiting.commanders[1].started


def test_a_formation_the_peer_held_is_held_after_a_takeover() -> None:
    c = core()
    report = dataclasses.replace(peer(Phase.HOLD, 10.0).report, commanded_altitude=7.5)
    apply_decision(
        Decision((1, 2), OwnState.ACTIVE, False, "",
                 (Transition(TransitionKind.TAKEOVER, 2, 0.0, 10.4, "peer silent"),)),
        c.commanders, 1, 0.0, PeerReport(report, 0.0))
    taken = c.commanders[2]
    assert taken.hold is not None and taken.hold.phase == Phase.HOLD
    assert taken.mission_time(50.0) == 10.0
    plan = taken.command(50.0, None, None)
    assert plan.phase == Phase.HOLD and plan.position[2] == 7.5
    assert plan.position[:2].tolist() == taken.trajectory.sample(10.0).position[:2].tolist()


def test_a_period_warns_of_its_transitions_lost_agents_and_a_start_without_some() -> None:
    period = StationPeriod(
        (Transition(TransitionKind.TAKEOVER, 2, 10.0, 31.254, "peer silent for 1.5 s"),
         Transition(TransitionKind.HANDBACK, 2, 10.0, None, "peer back")),
        GateDecision(0.0, None, (3, 5)), (), ("formation1: quad2 lost: no status for 2 s",))
    assert period.warning_lines("formation1/ground_station") == [
        "formation1/ground_station: takeover formation2 (peer silent for 1.5 s) "
        "from mission time 31.25 s",
        "formation1/ground_station: hand-back formation2 (peer back)",
        "formation1: quad2 lost: no status for 2 s",
        "formation1/ground_station: starting without agents [3, 5]"]
    assert StationPeriod((), None, ()).warning_lines("formation1/ground_station") == []
