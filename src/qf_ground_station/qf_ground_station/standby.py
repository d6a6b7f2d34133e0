"""Hot-standby arbitration between the two ground stations (paper, Section 2).

"These stations also act as standby to each other in case of malfunction of either
unit and therefore continuously exchange the status information." Each station
publishes a ``GroundStationStatus`` heartbeat every period listing the formations
it commands (``covering``); :class:`StandbyArbiter` turns the peer's heartbeats into
the set of formations this station must command now.

The rule: a formation is commanded by exactly one station
------------------------------------------------------------
Let *O* own formation F and *C* be its peer. A heartbeat is *fresh* while it was
received at most ``heartbeat_timeout`` ago.

Own formation (states ``listening`` -> ``active`` or ``standby``)
    * ``listening``: after start (first :meth:`StandbyArbiter.update`), and after
      any gap longer than ``heartbeat_timeout`` between two updates (the station
      was frozen, the peer may have taken over), the station commands nothing for
      ``startup_grace`` (default ``heartbeat_timeout``) and listens. It does not
      wait for a peer to exist: when the grace ends it goes ``active`` unless a
      fresh peer heartbeat lists F in ``covering``, in which case it goes
      ``standby``.
    * ``standby``: the station commands nothing of F and publishes heartbeats
      that do not list F (``ready`` in the note): this asks for F back. It goes
      ``active`` as soon as the newest peer heartbeat no longer lists F, or the
      peer's heartbeat is stale (the peer died while covering). It then resumes
      from the peer's last reported ``covering_mission_time`` for F plus the time
      elapsed since that report.
    * ``active``: it keeps commanding F. The owner has priority: if a peer ever
      lists F while the owner is active (only possible after the two stations
      could not hear each other), the *peer* yields.

Peer's formation P (states ``idle`` -> ``covering``)
    * Takeover: once out of ``listening``, when the peer was heard at least once,
      its heartbeat is stale, and P was last known to be commanded by the peer
      (its last heartbeat listed P, or this station handed P back and the peer has
      not listed it since), the station covers P, starting from the peer's last
      reported mission time for P plus the time elapsed since that report.
    * Hand-back: while covering, when the peer's heartbeats have been fresh without
      a gap for ``handback_hold`` and its newest heartbeat does not list P, the
      station stops commanding P. It publishes that in its next heartbeat; the
      owner resumes only after receiving it.
    * Yield: while covering, a fresh peer heartbeat that lists P ends the cover at
      once.

Why no two stations command F at once: the owner leaves ``standby`` only on a
heartbeat that does not list F, sent by the covering station *after* it stopped
commanding F (or when that station is silent, i.e. dead). The coverer starts only
when the owner is silent (dead). A restarted owner listens for ``startup_grace``
first, which must exceed twice the largest message delay: a coverer that took F
over just before it heard the restarted owner's first heartbeat has its heartbeat
listing F delivered before the grace ends. The guarantee therefore holds
when a silent station is a dead one; a partition between live stations is resolved
deterministically (the coverer yields) once they hear each other again.

Mission time is passed in seconds; ``now`` is always the node clock in seconds.
Report ages use the heartbeat ``stamp`` (the stations share the ROS clock); a
stamp that is not finite or lies in the future falls back to the receive time.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Final

from qf_core.checks import finite_number, is_finite_number, positive_number
from qf_core.state_machine import Freshness, StateMachine

__all__ = [
    "HANDBACK_HOLD_DEFAULT",
    "HEARTBEAT_TIMEOUT_DEFAULT",
    "Decision",
    "OwnState",
    "PeerStatus",
    "StandbyArbiter",
    "Transition",
    "TransitionKind",
]

HEARTBEAT_TIMEOUT_DEFAULT: Final = 0.3
"""Default heartbeat timeout [s]: three 10 Hz heartbeat periods."""
HANDBACK_HOLD_DEFAULT: Final = 1.0
"""Default time the owner's heartbeat must be fresh before a hand-back [s]."""


class OwnState(StrEnum):
    """What a station does with its own formation (``Decision.own_state``)."""

    LISTENING = "listening"
    """Commanding nothing for the grace time: the peer may be covering the formation."""
    ACTIVE = "active"
    """Commanding the own formation."""
    STANDBY = "standby"
    """Not commanding it while the peer covers it, and asking for it back (``ready``)."""


class TransitionKind(StrEnum):
    """What changed in what a station commands (``Transition.kind``)."""

    START = "start"
    """This station starts commanding its own formation on its own mission clock."""
    RESUME = "resume"
    """This station resumes its own formation from the mission time in the transition."""
    TAKEOVER = "takeover"
    """This station starts covering the peer's formation from the given mission time."""
    HANDBACK = "hand-back"
    """This station stops covering the peer's formation: the peer is back and ready."""
    YIELD = "yield"
    """This station stops covering the peer's formation: the peer commands it already."""
    SUSPEND = "suspend"
    """This station stops commanding a formation after it was frozen; it listens again."""


class _Cover(StrEnum):
    """What this station does with the peer's formation."""

    IDLE = "idle"
    """Not commanding it, and not the last station known to have commanded it."""
    COVERING = "covering"
    """Commanding it."""
    HANDED_BACK = "handed-back"
    """Not commanding it any more (handed back, or suspended while covering), and the
    peer has not listed it since: if the peer falls silent, nobody commands it."""



def _not_below(value: object, bound: float, name: str, bound_name: str) -> float:
    """Return ``value`` as a float >= ``bound``, or raise ValueError naming ``name``."""
    number = finite_number(value, name)
    if number < bound:
        raise ValueError(
            f"{name}: expected a finite number >= {bound_name} [s] but found {value!r}")
    return number


@dataclass(frozen=True)
class PeerStatus:
    """The fields of the peer's ``GroundStationStatus`` the arbiter needs.

    :param station: node name of the peer station.
    :param formation: formation the peer owns.
    :param covering: formations the peer commands now.
    :param mission_time: mission time of the peer's own formation [s].
    :param covering_mission_time: mission time of each formation in ``covering``, in
        that order [s].
    :param commanded_altitude: VL altitude the peer commands for its own formation
        [m; world z].
    :param covering_altitude: VL altitude of each formation in ``covering`` [m; world z];
        may be empty.
    :param stamp: when the peer sent the heartbeat [s; station clock].
    :raises ValueError: when ``covering_mission_time`` (or a non-empty
        ``covering_altitude``) does not match ``covering`` in length, or
        ``mission_time`` is not finite.
    """

    station: str
    formation: int
    covering: tuple[int, ...]
    mission_time: float
    covering_mission_time: tuple[float, ...]
    commanded_altitude: float
    covering_altitude: tuple[float, ...]
    stamp: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "covering", tuple(int(f) for f in self.covering))
        object.__setattr__(self, "covering_mission_time",
                           tuple(float(m) for m in self.covering_mission_time))
        object.__setattr__(self, "covering_altitude",
                           tuple(float(a) for a in self.covering_altitude))
        if len(self.covering_mission_time) != len(self.covering):
            raise ValueError(
                f"PeerStatus.covering_mission_time: expected {len(self.covering)} values "
                f"(one per covered formation) but found {len(self.covering_mission_time)}"
            )
        if self.covering_altitude and len(self.covering_altitude) != len(self.covering):
            raise ValueError(
                f"PeerStatus.covering_altitude: expected {len(self.covering)} values "
                f"(one per covered formation) or none but found {len(self.covering_altitude)}"
            )
        finite_number(self.mission_time, "PeerStatus.mission_time")

    def covered_mission_time(self, formation: int) -> float | None:
        """Mission time the peer reports for ``formation`` [s], None when not covered."""
        if formation in self.covering:
            return self.covering_mission_time[self.covering.index(formation)]
        return None


@dataclass(frozen=True)
class Transition:
    """A change in what this station commands.

    :param kind: ``start``, ``resume``, ``takeover``, ``hand-back``, ``yield`` or
        ``suspend``.
    :param formation: the formation concerned.
    :param at: time of the change [s; node clock].
    :param mission_time: for ``resume`` and ``takeover``, the mission time to command
        the formation from at ``at`` [s]; None otherwise (``start``: the station's own
        mission clock).
    :param reason: why, in a few words.
    """

    kind: TransitionKind
    formation: int
    at: float
    mission_time: float | None
    reason: str


@dataclass(frozen=True)
class Decision:
    """What the station must do now.

    :param commands: formations to command now, ascending; publish it as ``covering``.
    :param own_state: ``listening``, ``active`` or ``standby``.
    :param peer_fresh: True when the peer's heartbeat is fresh.
    :param note: one line for the heartbeat's ``note``.
    :param transitions: changes made by this update, in the order they happened;
        empty when nothing changed.
    """

    commands: tuple[int, ...]
    own_state: OwnState
    peer_fresh: bool
    note: str
    transitions: tuple[Transition, ...] = ()


class StandbyArbiter:
    """Decides which formations a ground station commands (see the module docstring).

    :param own_formation: formation this station owns (1 or 2 in the paper).
    :param peer_formation: formation the peer station owns.
    :param heartbeat_timeout: the peer is presumed dead when no heartbeat was
        received for longer than this [s].
    :param handback_hold: while covering, the returning owner's heartbeat must be
        fresh for this long before the formation is handed back [s].
    :param startup_grace: listening time after start before the own formation is
        commanded [s]; default ``heartbeat_timeout``. Must exceed twice the largest
        message delay between the stations.
    :param discovery_grace: listening time after the process starts, before the
        first decision [s]; default ``startup_grace``. A restarted station must
        hear a covering peer before it could go active, and DDS discovery of a
        new process takes far longer than one message delay (seconds on a
        loaded host), so this is longer than the grace after a freeze.
    :raises ValueError: naming the parameter, when a value is out of range.
    """

    def __init__(self, own_formation: int, peer_formation: int,
                 heartbeat_timeout: float = HEARTBEAT_TIMEOUT_DEFAULT, *,
                 handback_hold: float = HANDBACK_HOLD_DEFAULT,
                 startup_grace: float | None = None,
                 discovery_grace: float | None = None) -> None:
        for name, formation in (("own_formation", own_formation),
                                ("peer_formation", peer_formation)):
            if not isinstance(formation, int) or isinstance(formation, bool) or formation < 1:
                raise ValueError(
                    f"{name}: expected a formation number >= 1 but found {formation!r}")
        if own_formation == peer_formation:
            raise ValueError(
                f"peer_formation: expected a formation other than own_formation {own_formation} "
                f"but found {peer_formation}"
            )
        self._own = own_formation
        self._peer = peer_formation
        self._timeout = positive_number(heartbeat_timeout, "heartbeat_timeout")
        self._hold = _not_below(handback_hold, 0.0, "handback_hold", "0")
        self._grace = _not_below(heartbeat_timeout if startup_grace is None else startup_grace,
                                 0.0, "startup_grace", "0")
        self._discovery_grace = _not_below(
            self._grace if discovery_grace is None else discovery_grace, self._grace,
            "discovery_grace", f"startup_grace {self._grace}")
        self._discovered = False  # True once the first listening period is over

        self._own_state: StateMachine[OwnState] = StateMachine(OwnState.LISTENING)
        self._last_update: float | None = None

        self._cover: StateMachine[_Cover] = StateMachine(_Cover.IDLE)
        self._cover_start_mission: float | None = None  # mission time at takeover [s]

        self._peer_status: PeerStatus | None = None
        self._peer_link = Freshness(self._timeout)
        # (mission time [s], at [s]) of the newest report for each formation
        self._peer_formation_report: tuple[float, float] | None = None
        self._own_formation_report: tuple[float, float] | None = None

    @property
    def latest_peer_status(self) -> PeerStatus | None:
        """The newest heartbeat received from the peer, None before the first."""
        return self._peer_status

    def peer_fresh(self, now: float) -> bool:
        """True when a peer heartbeat was received at most ``heartbeat_timeout`` ago.

        :param now: current time [s; node clock].
        """
        return self._peer_link.fresh(now)

    def on_peer_status(self, peer_status: PeerStatus, now: float) -> bool:
        """Take a heartbeat from the peer station.

        :param peer_status: the converted ``GroundStationStatus``.
        :param now: arrival time [s; node clock].
        :return: True when taken; False when it is for another formation than the
            peer's, or it is not newer than the newest heartbeat while that one is
            still fresh (duplicate or out of order).
        """
        if peer_status.formation != self._peer:
            return False
        latest = self._peer_status
        if (latest is not None and peer_status.stamp <= latest.stamp
                and self.peer_fresh(now)):
            return False
        self._peer_link.hear(now)
        self._peer_status = peer_status

        at = self._report_time(peer_status, now)
        if self._peer in peer_status.covering:
            self._peer_formation_report = (peer_status.mission_time, at)
            if self._cover.state is _Cover.HANDED_BACK:
                self._cover.move(_Cover.IDLE, now)
        own_mission = peer_status.covered_mission_time(self._own)
        if own_mission is not None:
            self._own_formation_report = (own_mission, at)
        return True

    @staticmethod
    def _report_time(status: PeerStatus, received_at: float) -> float:
        stamp = status.stamp
        if is_finite_number(stamp) and stamp <= received_at:
            return float(stamp)
        return received_at

    def _cover_mission_time(self, now: float) -> float | None:
        """Mission time of the peer's formation now while covering it [s], else None."""
        since = self._cover.time_in_state(now)
        if self._cover.state is not _Cover.COVERING or since is None:
            return None
        assert self._cover_start_mission is not None
        return self._cover_start_mission + since

    def update(self, now: float) -> Decision:
        """Decide what to command now.

        Call it every heartbeat period, then publish the heartbeat with ``covering =
        decision.commands``; publish commands only for formations in the newest
        decision, and only while that decision is recent (call ``update`` before
        publishing commands, or at least every ``heartbeat_timeout``): after a longer
        gap the next call answers ``suspend`` and listens again, because the peer may
        have taken over meanwhile.

        :param now: current time [s; node clock].
        :return: the decision, with the transitions made by this call.
        """
        transitions: list[Transition] = []
        own = self._own_state
        last = self._last_update

        # Frozen for longer than the timeout: the peer may have taken over; listen again.
        if last is not None and now - last > self._timeout:
            why = f"no update for {now - last:.3f} s"
            if own.state is OwnState.ACTIVE:
                transitions.append(Transition(TransitionKind.SUSPEND, self._own, now, None, why))
            if self._cover.state is _Cover.COVERING:
                transitions.append(Transition(TransitionKind.SUSPEND, self._peer, now, None, why))
                self._stop_covering(last, handed_back=True)
            own.enter(OwnState.LISTENING, now)
        elif last is None:
            own.enter(OwnState.LISTENING, now)
        self._last_update = now

        fresh = self.peer_fresh(now)
        status = self._peer_status
        peer_lists_own = fresh and status is not None and self._own in status.covering
        peer_lists_peer = fresh and status is not None and self._peer in status.covering

        # Peer's formation first: a hand-back or yield never depends on the own state.
        if self._cover.state is _Cover.COVERING:
            fresh_for = self._peer_link.fresh_for(now)
            if peer_lists_peer:
                transitions.append(Transition(TransitionKind.YIELD, self._peer, now, None,
                                              f"{status.station if status else 'peer'} "
                                              f"commands formation {self._peer}"))
                self._stop_covering(now, handed_back=False)
            elif fresh_for is not None and fresh_for >= self._hold:
                transitions.append(Transition(TransitionKind.HANDBACK, self._peer, now, None,
                                              f"peer fresh for {fresh_for:.3f} s and ready"))
                self._stop_covering(now, handed_back=True)

        # Own formation.
        grace = self._grace if self._discovered else self._discovery_grace
        listened = own.time_in_state(now)
        if own.state is OwnState.LISTENING and listened is not None and listened >= grace:
            self._discovered = True
            if peer_lists_own:
                own.move(OwnState.STANDBY, now)
            else:
                transitions.append(self._resume_own(now, "startup grace over"))
        elif own.state is OwnState.STANDBY and not peer_lists_own:
            why = ("peer no longer covers it" if fresh else "peer heartbeat stale")
            transitions.append(self._resume_own(now, why))

        # Takeover of the peer's formation.
        if (self._cover.state is not _Cover.COVERING and own.state is not OwnState.LISTENING
                and status is not None and not fresh
                and self._peer_formation_report is not None
                and (self._peer in status.covering or self._cover.state is _Cover.HANDED_BACK)):
            mission, at = self._peer_formation_report
            start_mission = mission + (now - at)
            self._cover.move(_Cover.COVERING, now)
            self._cover_start_mission = start_mission
            transitions.append(Transition(
                TransitionKind.TAKEOVER, self._peer, now, start_mission,
                f"peer heartbeat stale ({self._peer_link.age(now):.3f} s)"))

        if own.state is OwnState.ACTIVE:
            # The owner commands its formation: a peer's report for it is obsolete.
            self._own_formation_report = None
        return self._decision(now, fresh, tuple(transitions))

    def _resume_own(self, now: float, why: str) -> Transition:
        self._own_state.move(OwnState.ACTIVE, now, why)
        report = self._own_formation_report
        self._own_formation_report = None
        if report is None:
            return Transition(TransitionKind.START, self._own, now, None, why)
        mission, at = report
        return Transition(TransitionKind.RESUME, self._own, now, mission + (now - at), why)

    def _stop_covering(self, at: float, *, handed_back: bool) -> None:
        """Stop covering the peer's formation; ``at`` is the last time it was commanded.

        :param handed_back: True for a hand-back or a suspension (the formation stays
            this station's to take over again until the peer lists it), False for a
            yield (the peer commands it).
        """
        mission = self._cover_mission_time(at)
        if handed_back and mission is not None:
            # Handed back, not yet taken: the newest knowledge of the peer formation's
            # mission clock is this station's own.
            self._peer_formation_report = (mission, at)
        self._cover.move(_Cover.HANDED_BACK if handed_back else _Cover.IDLE, at)
        self._cover_start_mission = None

    def _decision(self, now: float, fresh: bool, transitions: tuple[Transition, ...]) -> Decision:
        own_state = self._own_state.state
        covering = self._cover.state is _Cover.COVERING
        commands: list[int] = []
        if own_state is OwnState.ACTIVE:
            commands.append(self._own)
        if covering:
            commands.append(self._peer)
        if own_state is OwnState.LISTENING:
            note = f"listening: formation {self._own} not commanded yet"
        elif own_state is OwnState.STANDBY:
            note = f"standby: ready to resume formation {self._own}"
        else:
            note = f"commanding formation {self._own}"
        if covering:
            note += f"; covering formation {self._peer}"
        if transitions:
            note += " (" + ", ".join(f"{t.kind} {t.formation}" for t in transitions) + ")"
        return Decision(
            commands=tuple(sorted(commands)),
            own_state=own_state,
            peer_fresh=fresh,
            note=note,
            transitions=transitions,
        )
