"""How a ground station coordinates with its agents and its peer (pure, no rclpy).

* The start gate (:class:`StartGate`): the mission of the own formation starts
  when every agent of the formation has reported (or ``agent_wait_timeout`` has
  passed since the station started), and the peer station is ready too (or
  ``peer_start_wait`` has passed since this station was ready), so that both
  formations fly on one mission clock; a peer that flies already is joined at
  its mission time.
* The standby arbiter's grace (:func:`make_arbiter`): a station listens for a
  peer that covers its formation before commanding it.
* Handling the arbiter's decision (:func:`apply_decision`): commanders start
  and stop with the transitions.
* The other formation's report (:func:`other_formation_report`): altitude and
  footprint of the formation the height separation is kept against.
* The heartbeat (:func:`heartbeat`), as :class:`StationReport`.
* :class:`StationCore` puts them together for the node: what to command each
  command period, the operator's hold and land, and the heartbeat.

Times are seconds on the node clock; mission times are seconds of a mission.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from qf_core.checks import position_problem
from qf_core.vocabulary import Phase, StationPhase
from qf_mission import Mission
from qf_mission.reshape import OtherFormation, SlotTable, TransitionCheck
from qf_mission.separation import Footprint

from .commander import FormationCommander, VirtualLeaderCommandPlan
from .formation_changes import FormationChanges, ReshapeRequest, in_use_by
from .goal_runner import GoalLimits, GoalRunner
from .settings import StationSettings
from .standby import (
    Decision,
    OwnState,
    PeerStatus,
    StandbyArbiter,
    Transition,
    TransitionKind,
)

Vector3 = tuple[float, float, float]


@dataclass(frozen=True)
class StationReport:
    """What a station's heartbeat (``GroundStationStatus``) says.

    :param station: node name of the station, e.g. ``formation1/ground_station``.
    :param formation: formation it owns.
    :param covering: formations it commands now.
    :param covering_mission_time: mission time of each, in that order [s].
    :param covering_altitude: commanded virtual-leader altitude of each [m; world z].
    :param phase: :class:`~qf_core.vocabulary.StationPhase` or the mission phase.
    :param mission_time: mission time of its own formation [s].
    :param commanded_altitude: VL altitude it commands for its own formation [m; world z].
    :param altitude_hold: True while it holds its altitude for the height separation.
    :param note: one line on what it is doing.
    :param agents_lost: own agents heard from before but silent for ``agent_lost_timeout``.
    :param shape: shape in force of its own formation.
    :param members: its own formation's quadcopters, in agent order.
    :param offsets: their offsets now (mid-way through a running reshape, so that a
        station taking over holds the slots where they are, never jumps) [m; world].
    :param covering_position: commanded VL position of each covered formation [m; world]
        (a formation flown by goals is taken over where it is).
    """

    station: str
    formation: int
    covering: tuple[int, ...]
    covering_mission_time: tuple[float, ...]
    covering_altitude: tuple[float, ...]
    phase: str
    mission_time: float
    commanded_altitude: float
    altitude_hold: bool
    note: str
    agents_lost: tuple[int, ...] = ()
    shape: str = ""
    members: tuple[int, ...] = ()
    offsets: tuple[Vector3, ...] = ()
    covering_position: tuple[Vector3, ...] = ()


@dataclass(frozen=True)
class PeerReport:
    """The peer's newest heartbeat and when it arrived [s; node clock]."""

    report: StationReport
    received_at: float


@dataclass(frozen=True)
class GateDecision:
    """What the start gate says this period.

    :param start_at: mission time to start the own formation at [s]; None: keep waiting.
    :param note: the heartbeat note while waiting, None when it starts.
    :param started_without: agents that never reported, when the gate opens
        without them (said once, on the period it opens).
    """

    start_at: float | None
    note: str | None = None
    started_without: tuple[int, ...] = ()


class StartGate:
    """When the own formation's mission may start.

    :param agents: the formation's agents.
    :param has_peer: True when a peer station is configured.
    :param agent_wait_timeout: start without silent agents after this long [s].
    :param peer_start_wait: start without a ready peer after this long since ready [s].
    :param created: when the station started [s; node clock].
    """

    def __init__(self, agents: Iterable[int], *, has_peer: bool, agent_wait_timeout: float,
                 peer_start_wait: float, created: float) -> None:
        self.agents = frozenset(agents)
        self.has_peer = has_peer
        self.agent_wait_timeout = agent_wait_timeout
        self.peer_start_wait = peer_start_wait
        self.created = created
        self._seen: set[int] = set()
        self._ready_since: float | None = None

    @property
    def ready(self) -> bool:
        """True once every agent reported, or the agent wait is over."""
        return self._ready_since is not None

    def on_agent(self, agent: int) -> None:
        """An agent of the formation reported."""
        self._seen.add(agent)

    def decide(self, now: float, peer: PeerReport | None) -> GateDecision:
        """Whether to start now, and from which mission time.

        :param now: current time [s; node clock].
        :param peer: the peer's newest heartbeat while it is fresh, else None.
        """
        missing = tuple(sorted(self.agents - self._seen))
        if missing and now - self.created < self.agent_wait_timeout:
            return GateDecision(None, f"waiting for agents {list(missing)}")
        started_without: tuple[int, ...] = ()
        if self._ready_since is None:
            self._ready_since = now
            started_without = missing
        waited = now - self._ready_since
        if peer is None:
            if self.has_peer and waited < self.peer_start_wait:
                return GateDecision(None, "ready, waiting for the peer station")
            return GateDecision(0.0, None, started_without)
        if peer.report.phase == StationPhase.WAITING:
            if waited < self.peer_start_wait:
                return GateDecision(None, "ready, waiting for the peer's agents")
            return GateDecision(0.0, None, started_without)
        if peer.report.phase in (StationPhase.READY, StationPhase.STANDBY):
            return GateDecision(0.0, None, started_without)
        # the peer flies already: join its mission clock (both plans share t = 0)
        return GateDecision(peer.report.mission_time + (now - peer.received_at), None,
                            started_without)


def commanders_for(mission: Mission, formation: int, peer_formation: int,
                   source: str) -> tuple[int, dict[int, FormationCommander]]:
    """The peer (0: none) and a commander for every formation a station may command.

    A peer that is not in the mission, or is the station's own formation, is none.

    :param source: where the mission comes from, for the message.
    :raises ValueError: when ``formation`` is not in the mission.
    """
    if formation not in mission.formation_ids:
        raise ValueError(f"ground station: formation {formation} is not in {source} "
                         f"(formations: {list(mission.formation_ids)})")
    ok = peer_formation in mission.formation_ids and peer_formation != formation
    peer = peer_formation if ok else 0
    return peer, {
        f: FormationCommander(mission.formation(f), mission.min_altitude_separation,
                              mission.footprint_margin)
        for f in ((formation, peer) if peer else (formation,))}


def make_arbiter(formation: int, peer: int, heartbeat_timeout: float, handback_hold: float,
                 discovery_grace: float) -> StandbyArbiter | None:
    """The standby arbiter of a station, None without a peer (``peer`` 0).

    The discovery grace (listening after start, before commanding) is at least
    ``heartbeat_timeout``, the arbiter's grace after a freeze.
    """
    if not peer:
        return None
    return StandbyArbiter(formation, peer, heartbeat_timeout, handback_hold=handback_hold,
                          discovery_grace=max(discovery_grace, heartbeat_timeout))


def apply_decision(decision: Decision, commanders: Mapping[int, FormationCommander],
                   own: int, now: float, peer: PeerReport | None = None) -> str | None:
    """Start and stop the commanders as the arbiter's transitions say.

    A takeover or resume starts the formation's mission clock at the transition's
    mission time; a hand-back, yield or suspend stops the peer's formation (the
    own one keeps its clock, it resumes from it). A takeover flies the members and
    offsets of the peer's last heartbeat, so a reshaped formation keeps its shape.

    :return: the heartbeat note the decision sets, None to keep the present one.
    """
    note = None
    for t in decision.transitions:
        commander = commanders[t.formation]
        if t.kind in (TransitionKind.TAKEOVER,
                      TransitionKind.RESUME) and t.mission_time is not None:
            commander.start(now, t.mission_time)
            if t.formation != own and peer is not None and peer.report.members:
                commander.adopt(SlotTable.fixed(peer.report.members,
                                                np.array(peer.report.offsets),
                                                peer.report.shape), t.mission_time)
            if t.formation != own and peer is not None:
                adopt_hold(commander, peer.report, now)
            elif commander.plan.interactive and peer is not None:  # resumed from the peer
                adopt_goal_flight(commander, peer.report, t.formation, now)
        elif t.kind in (TransitionKind.HANDBACK, TransitionKind.YIELD,
                        TransitionKind.SUSPEND) and t.formation != own:
            commander.stop()
        note = f"{t.kind} formation{t.formation}"
    if decision.own_state == OwnState.STANDBY:
        note = decision.note
    return note


def adopt_hold(commander: FormationCommander, report: StationReport, now: float) -> None:
    """Hold or land a formation taken over as the peer did (its heartbeat's phase).

    The peer's clock stood still while it held, so its reported mission time names
    the held point of the plan; the altitude is the one it commanded.
    """
    if commander.plan.interactive:
        adopt_goal_flight(commander, report, commander.plan.id, now)
    elif report.phase in (Phase.HOLD, Phase.LAND):
        position, yaw = commander.held_where(report.mission_time, report.commanded_altitude)
        commander.hold_at(Phase(report.phase), report.mission_time, position, yaw, now)


def adopt_goal_flight(commander: FormationCommander, report: StationReport, formation: int,
                      now: float) -> None:
    """Take over a formation flown by goals (``plan: interactive``) as ``report`` has it.

    The goal the other station flew is not known here: the formation holds where that
    station's VL was (lands, when it was landing) until the next goal; one still on the
    ground is not started, and waits for its takeoff.
    """
    for f, t, position in zip(report.covering, report.covering_mission_time,
                              report.covering_position):
        if f != formation:
            continue
        phase = report.phase if f == report.formation else Phase.HOLD
        if (phase in (StationPhase.WAITING, StationPhase.READY, StationPhase.STANDBY)
                or not position[2] > 0.0):  # a VL on the ground: never taken off
            commander.stop()  # it waits for a takeoff goal
            return
        commander.hold_at(Phase.LAND if phase == Phase.LAND else Phase.HOLD, t,
                          np.asarray(position, dtype=float), commander.leader(now)[1], now)
        return
    commander.stop()  # the peer did not say where it is: nothing to continue


def other_formation_report(formation: int, formation_ids: Iterable[int],
                           commanders: Mapping[int, FormationCommander],
                           commanding: Collection[int], peer: PeerReport | None,
                           now: float) -> tuple[float | None, Footprint | None]:
    """Altitude [m; world z] and footprint of the formation other than ``formation``.

    From this station's own command when it commands that formation too;
    otherwise from the peer's last heartbeat (fresh or not), the footprint being
    where the plan puts that formation at the reported mission time plus the
    report's age. (None, None) when nothing is known.
    """
    other = next((f for f in formation_ids if f != formation), None)
    if other is None:
        return None, None
    if other in commanders and other in commanding:
        commander = commanders[other]
        if commander.last is not None:
            position = commander.last.position
            return float(position[2]), commander.footprint(position)
    if peer is None or other not in commanders:
        return None, None
    age = now - peer.received_at
    report = peer.report
    if commanders[other].plan.interactive:  # flown by goals this station does not know
        held = reported_position(report, other)
        if held is None:
            return None, None
        return float(held[2]), commanders[other].footprint(held)
    for f, t, altitude in zip(report.covering, report.covering_mission_time,
                              report.covering_altitude):
        if f == other:
            return float(altitude), commanders[other].planned_footprint(t + age)
    return None, None


def reported_position(report: StationReport, formation: int) -> np.ndarray | None:
    """The VL position [m; world] a heartbeat gives for ``formation``, None if none."""
    for f, position in zip(report.covering, report.covering_position):
        if f == formation:
            return np.asarray(position, dtype=float)
    return None


def heartbeat(station: str, formation: int, commanders: Mapping[int, FormationCommander],
              commanding: Iterable[int], *, has_peer: bool, ready: bool, note: str,
              now: float, agents_lost: tuple[int, ...] = ()) -> StationReport:
    """The heartbeat of a station at ``now`` [s].

    Phase: ``standby`` while the peer covers the own formation, ``waiting`` or
    ``ready`` before the own mission starts, then the commanded mission phase.
    """
    own = commanders[formation]
    covering = tuple(int(f) for f in commanding)
    if formation not in covering and has_peer:
        phase: str = StationPhase.STANDBY
    elif not own.started:
        phase = StationPhase.READY if ready else StationPhase.WAITING
    else:
        phase = own.last.phase if own.last is not None else StationPhase.READY
    return StationReport(
        station=station, formation=formation, covering=covering,
        covering_mission_time=tuple(commanders[f].mission_time(now) for f in covering),
        covering_altitude=tuple(commanders[f].altitude(now) for f in covering),
        covering_position=tuple(_vector(commanders[f].leader(now)[0]) for f in covering),
        phase=phase, mission_time=own.mission_time(now),
        commanded_altitude=own.altitude(now),
        altitude_hold=bool(own.last is not None and own.last.altitude_held), note=note,
        agents_lost=agents_lost,
        shape=own.slots.shape, members=own.slots.members,
        offsets=tuple((float(x), float(y), float(z))
                      for x, y, z in own.slots.at(own.mission_time(now))))


def _vector(p: np.ndarray) -> Vector3:
    return (float(p[0]), float(p[1]), float(p[2]))


@dataclass(frozen=True)
class StationPeriod:
    """What one command period decided, for the node to publish and log.

    :param transitions: the arbiter's changes this period, in order.
    :param gate: the start gate's answer, when it was asked this period.
    :param commands: (formation, plan, seq) to send on every uplink of the formation.
    :param agent_lines: own agents lost or heard again this period, to log as warnings.
    """

    transitions: tuple[Transition, ...]
    gate: GateDecision | None
    commands: tuple[tuple[int, VirtualLeaderCommandPlan, int], ...]
    agent_lines: tuple[str, ...] = ()

    def warning_lines(self, station: str) -> list[str]:
        """The warnings of this period for the station named ``station``, in order: each
        transition (from which mission time [s]), the agents lost or heard again, and the
        agents the start gate opened without."""
        lines = []
        for t in self.transitions:
            since = "" if t.mission_time is None else f" from mission time {t.mission_time:.2f} s"
            lines.append(f"{station}: {t.kind} formation{t.formation} ({t.reason}){since}")
        lines += self.agent_lines
        if self.gate is not None and self.gate.started_without:
            lines.append(f"{station}: starting without agents {list(self.gate.started_without)}")
        return lines


class StationCore:
    """The decisions of one ground station, fed by its node.

    :param mission: the validated mission.
    :param settings: the station's parameters.
    :param now: start time [s; node clock].
    :raises ValueError: when the station's formation is not in the mission.
    """

    def __init__(self, mission: Mission, settings: StationSettings, now: float) -> None:
        s = settings
        self.mission, self.formation = mission, s.formation
        self.peer, self.commanders = commanders_for(mission, s.formation, s.peer_formation,
                                                    s.mission_file)
        self.arbiter = make_arbiter(s.formation, self.peer, s.heartbeat_timeout,
                                    s.handback_hold, s.discovery_grace)
        self.gate = StartGate(mission.formation(s.formation).agent_ids, has_peer=bool(self.peer),
                              agent_wait_timeout=s.agent_wait_timeout,
                              peer_start_wait=s.peer_start_wait, created=now)
        self.commanding: tuple[int, ...] = (s.formation,) if not self.peer else ()
        self.note = "waiting for agents"
        self.positions: dict[int, Vector3] = {}
        self._peer: PeerReport | None = None
        self._seq = 0
        self._heard: dict[int, float] = {}  # own agent -> its latest status [s; node clock]
        self._lost_timeout = s.agent_lost_timeout
        self._lost: tuple[int, ...] = ()  # as last logged
        self.changes = FormationChanges(mission, self.commanders[s.formation],
                                        s.join_duration)
        self.land_ordered = False  # /qf/land_all heard: land all it commands, start none
        self.modes: dict[int, str] = {}  # own agent -> its latest mode (AgentMode)
        self._dropped: set[int] = set()  # released, landed and dropped
        self.goals = GoalRunner(
            mission, self.commanders,
            GoalLimits(s.goal_speed, s.takeoff_duration, s.goal_tolerance,
                       s.goal_settle_timeout),
            lambda: self.commanding, self.other_path, self.positions, self.modes,
            s.formation, lambda: self.land_ordered)

    def on_agent(self, agent: int, formation: int, position: Vector3,
                 now: float, mode: str = "") -> str | None:
        """A status of an own agent at ``now`` [s]: it is up, and where it is [m; world].

        :param agent: the quadcopter the status names; :param formation: the formation
            it names; :param position: its position [m; world], NaN before odometry;
            :param mode: its mode (:class:`~qf_core.vocabulary.AgentMode`).
        :return: None when taken, else why it was refused (another formation's or an
            unknown quadcopter, a position that is infinite or absurd).
        """
        own = self.recipients(self.formation)  # members now, and those leaving
        if formation == self.formation and agent in self._dropped and agent not in own:
            return None  # released and landed: it may report on, nothing to take
        if formation != self.formation or agent not in own:
            return (f"status naming quad{agent} of formation {formation}, expected one of "
                    f"{sorted(own)} of formation {self.formation}")
        if not all(math.isnan(v) for v in position):  # NaN: up, no odometry yet
            problem = position_problem(position, f"quad{agent} position")
            if problem is not None:
                return problem
        self.gate.on_agent(agent)
        self.positions[agent] = position
        self.modes[agent] = mode
        self._heard[agent] = now
        return None

    def on_landed(self, agent: int) -> bool:
        """An own agent reports ``landed``: True when it was leaving and is dropped now
        (its uplink goes, and it is no longer reported lost)."""
        if not self.changes.landed(agent):
            return False
        self._dropped.add(agent)
        self.positions.pop(agent, None)
        self._heard.pop(agent, None)
        return True

    def agents_lost(self, now: float) -> tuple[int, ...]:
        """Own agents heard from before and silent for ``agent_lost_timeout`` at ``now`` [s]."""
        return tuple(sorted(a for a, at in self._heard.items() if now - at > self._lost_timeout))

    def _agent_lines(self, now: float) -> tuple[str, ...]:
        lost = self.agents_lost(now)
        gone = [a for a in lost if a not in self._lost]
        back = [a for a in self._lost if a not in lost]
        self._lost = lost
        return tuple([f"formation{self.formation}: quad{a} lost: no status for "
                      f"{self._lost_timeout:g} s" for a in gone]
                     + [f"formation{self.formation}: quad{a} heard again" for a in back])

    def recipients(self, formation: int) -> tuple[int, ...]:
        """The quadcopters the commands of ``formation`` go to: members, then leaving ones."""
        members = self.commanders[formation].slots.members
        if formation != self.formation:
            return members
        return (*members, *sorted(self.changes.leaving - set(members)))

    def other_path(self, formation: int, now: float) -> OtherFormation | None:
        """The other formation's planned VL altitude and footprint τ seconds from ``now``.

        From this station's commander when it commands that formation, else from the
        peer's last heartbeat; None when unknown.
        """
        other = next((f for f in self.mission.formation_ids if f != formation), None)
        commander = self.commanders.get(other) if other is not None else None
        if commander is None:
            return None
        start: float | None = None
        if other in self.commanding and commander.started:
            start = commander.mission_time(now)
        elif self._peer is not None:
            report = self._peer.report
            for f, t in zip(report.covering, report.covering_mission_time):
                if f == other:
                    start = t + (now - self._peer.received_at)
        if start is None:
            return None
        t0 = start
        if commander.plan.interactive and other not in self.commanding:
            assert other is not None
            held = (reported_position(self._peer.report, other) if self._peer is not None
                    else None)  # its goals are not known here: where it is, held
            if held is None:
                return None
            place = (float(held[2]), commander.footprint(held))
            return lambda tau: place

        def at(tau: float) -> tuple[float, Footprint]:
            position = commander.trajectory.sample(t0 + tau).position
            return float(position[2]), commander.footprint(position, t0 + tau)
        return at

    def reconfigure(self, request: ReshapeRequest, now: float) -> TransitionCheck:
        """A ``reconfigure`` request of the own formation, checked and flown if it passes."""
        return self.changes.reshape(request, now, self.other_path(self.formation, now))

    def add_member(self, agent: int, offset: Vector3, start: Vector3,
                   now: float) -> TransitionCheck:
        """Take ``agent`` into the own formation (:meth:`FormationChanges.add`)."""
        tables = [(f, c.slots.members) for f, c in self.commanders.items()]
        return self.changes.add(agent, offset, start, now,
                                lambda a: in_use_by(self.mission, tables, a),
                                self.other_path(self.formation, now))

    def remove_member(self, agent: int, now: float) -> TransitionCheck:
        """Release ``agent`` from the own formation (:meth:`FormationChanges.remove`)."""
        return self.changes.remove(agent, now)

    def hold(self, now: float) -> TransitionCheck:
        """The operator's hold of the own formation at ``now`` [s] (service ``hold``)."""
        f, c = self.formation, self.commanders[self.formation]
        if f not in self.commanding or not c.started:
            return TransitionCheck(False, f"formation {f} is not commanded by this station "
                                          "now (mission not started, or in standby)")
        if c.hold is not None:
            return TransitionCheck(c.hold.phase == Phase.HOLD,
                                   f"formation {f} is in {c.hold.phase} already, since mission "
                                   f"time {c.hold.mission_time:.2f} s")
        c.hold_here(Phase.HOLD, now)
        assert c.hold is not None
        x, y, z = (float(v) for v in c.hold.position)
        return TransitionCheck(True, f"formation {f} held at ({x:.2f}, {y:.2f}, {z:.2f}) m, "
                                     f"mission time {c.mission_time(now):.2f} s")

    def land_all(self, now: float) -> str:
        """The land order (``/qf/land_all``) at ``now`` [s]: every formation it commands
        lands from where it is, now and after any takeover; its own does not start.

        :return: what it did, for the log.
        """
        self.land_ordered = True
        landing = self._land(now)
        self.note = "land ordered"
        if landing:
            return f"landing formations {landing}"
        return "land ordered: commanding no formation in flight (it will start none)"

    def _land(self, now: float) -> list[int]:
        landing = []
        for f in self.commanding:
            c = self.commanders[f]
            if c.started and (c.hold is None or c.hold.phase != Phase.LAND):
                c.hold_here(Phase.LAND, now)
                landing.append(f)
        return landing

    def on_peer(self, status: PeerStatus, report: StationReport, now: float) -> None:
        """A heartbeat of the peer station, received at ``now`` [s]."""
        if self.arbiter is not None and self.arbiter.on_peer_status(status, now):
            self._peer = PeerReport(report, now)

    def period(self, now: float) -> StationPeriod:
        """One command period at ``now`` [s]: arbitrate, start, command.

        The arbiter decides on fresh information every period: a station out of a
        freeze must not send commands from a decision made before it.
        """
        transitions: tuple[Transition, ...] = ()
        if self.arbiter is not None:
            decision = self.arbiter.update(now)
            transitions = decision.transitions
            note = apply_decision(decision, self.commanders, self.formation, now, self._peer)
            self.note = note if note is not None else self.note
            self.commanding = decision.commands
        own = self.commanders[self.formation]
        gate = None
        if self.land_ordered:
            self._land(now)  # a formation taken over since the order lands too
        elif self.formation in self.commanding and not own.started:
            gate = self._start(now)  # an interactive formation: ready, waits for takeoff
        commands = []
        top = max(self.mission.formation_ids)
        for formation in self.commanding:
            commander = self.commanders[formation]
            if not commander.started:
                continue
            altitude, footprint = other_formation_report(
                formation, self.mission.formation_ids, self.commanders, self.commanding,
                self._peer, now)
            # the lower-numbered formation takes the upper side when level
            plan = commander.command(now, altitude, footprint, prefer_above=formation < top)
            self._seq += 1
            commands.append((formation, plan, self._seq))
        return StationPeriod(transitions, gate, tuple(commands), self._agent_lines(now))

    def _start(self, now: float) -> GateDecision:
        fresh = self.arbiter is not None and self.arbiter.peer_fresh(now)
        gate = self.gate.decide(now, self._peer if fresh else None)
        if gate.start_at is not None and self.commanders[self.formation].plan.interactive:
            gate = GateDecision(None, "ready: waiting on the ground for a takeoff goal",
                                gate.started_without)
        if gate.start_at is None:
            self.note = gate.note if gate.note is not None else self.note
        else:
            self.commanders[self.formation].start(now, gate.start_at)
            self.note = f"mission started at mission time {gate.start_at:.2f} s"
        return gate

    def heartbeat(self, station: str, now: float) -> StationReport:
        """The heartbeat at ``now`` [s] of the station named ``station``."""
        return heartbeat(station, self.formation, self.commanders, self.commanding,
                         has_peer=bool(self.peer), ready=self.gate.ready, note=self.note,
                         now=now, agents_lost=self.agents_lost(now))
