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

import math
from dataclasses import dataclass
from typing import Final

__all__ = [
    "HANDBACK_HOLD_DEFAULT",
    "HEARTBEAT_TIMEOUT_DEFAULT",
    "KIND_HANDBACK",
    "KIND_RESUME",
    "KIND_START",
    "KIND_SUSPEND",
    "KIND_TAKEOVER",
    "KIND_YIELD",
    "OWN_ACTIVE",
    "OWN_LISTENING",
    "OWN_STANDBY",
    "Decision",
    "PeerStatus",
    "StandbyArbiter",
    "Transition",
]

HEARTBEAT_TIMEOUT_DEFAULT: Final = 0.3
"""Default heartbeat timeout [s]: three 10 Hz heartbeat periods."""
HANDBACK_HOLD_DEFAULT: Final = 1.0
"""Default time the owner's heartbeat must be fresh before a hand-back [s]."""

OWN_LISTENING: Final = "listening"
OWN_ACTIVE: Final = "active"
OWN_STANDBY: Final = "standby"

KIND_START: Final = "start"
"""This station starts commanding its own formation on its own mission clock."""
KIND_RESUME: Final = "resume"
"""This station resumes its own formation from the mission time in the transition."""
KIND_TAKEOVER: Final = "takeover"
"""This station starts covering the peer's formation from the given mission time."""
KIND_HANDBACK: Final = "hand-back"
"""This station stops covering the peer's formation: the peer is back and ready."""
KIND_YIELD: Final = "yield"
"""This station stops covering the peer's formation: the peer commands it already."""
KIND_SUSPEND: Final = "suspend"
"""This station stops commanding a formation after it was frozen; it listens again."""


def _finite(value: float) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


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
        if not _finite(self.mission_time):
            raise ValueError(
                f"PeerStatus.mission_time: expected a finite number but found {self.mission_time!r}"
            )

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

    kind: str
    formation: int
    at: float
    mission_time: float | None
    reason: str


@dataclass(frozen=True)
class Decision:
    """What the station must do now.

    :param commands: formations to command now, ascending; publish it as ``covering``.
    :param own_state: ``listening``, ``active`` or ``standby``.
    :param covering_peer: True while this station commands the peer's formation.
    :param peer_mission_time: mission time of the peer's formation now while
        covering it (takeover mission time plus time since the takeover) [s]; None
        when not covering.
    :param peer_fresh: True when the peer's heartbeat is fresh.
    :param ready: True in ``standby``: alive and asking for the own formation back.
    :param note: one line for the heartbeat's ``note``.
    :param transitions: changes made by this update, in the order they happened;
        empty when nothing changed.
    """

    commands: tuple[int, ...]
    own_state: str
    covering_peer: bool
    peer_mission_time: float | None
    peer_fresh: bool
    ready: bool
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
        if not _finite(heartbeat_timeout) or heartbeat_timeout <= 0.0:
            raise ValueError(
                "heartbeat_timeout: expected a finite number > 0 [s] "
                f"but found {heartbeat_timeout!r}"
            )
        if not _finite(handback_hold) or handback_hold < 0.0:
            raise ValueError(
                f"handback_hold: expected a finite number >= 0 [s] but found {handback_hold!r}"
            )
        grace = heartbeat_timeout if startup_grace is None else startup_grace
        if not _finite(grace) or grace < 0.0:
            raise ValueError(
                f"startup_grace: expected a finite number >= 0 [s] but found {grace!r}")

        self._own = own_formation
        self._peer = peer_formation
        self._timeout = float(heartbeat_timeout)
        self._hold = float(handback_hold)
        self._grace = float(grace)
        first = self._grace if discovery_grace is None else discovery_grace
        if not _finite(first) or first < self._grace:
            raise ValueError(
                f"discovery_grace: expected a finite number >= startup_grace {self._grace} [s] "
                f"but found {first!r}")
        self._discovery_grace = float(first)
        self._discovered = False  # True once the first listening period is over

        self._own_state: str = OWN_LISTENING
        self._listen_start: float | None = None
        self._last_update: float | None = None

        self._covering = False
        self._cover_start_time: float | None = None  # node clock at takeover [s]
        self._cover_start_mission: float | None = None  # mission time at takeover [s]
        self._handed_back_pending = False

        self._peer_status: PeerStatus | None = None
        self._peer_received_at: float | None = None
        self._peer_fresh_since: float | None = None
        # (mission time [s], at [s]) of the newest report for each formation
        self._peer_formation_report: tuple[float, float] | None = None
        self._own_formation_report: tuple[float, float] | None = None

    @property
    def own_formation(self) -> int:
        """Formation this station owns."""
        return self._own

    @property
    def peer_formation(self) -> int:
        """Formation the peer station owns."""
        return self._peer

    @property
    def latest_peer_status(self) -> PeerStatus | None:
        """The newest heartbeat received from the peer, None before the first."""
        return self._peer_status

    def peer_fresh(self, now: float) -> bool:
        """True when a peer heartbeat was received at most ``heartbeat_timeout`` ago.

        :param now: current time [s; node clock].
        """
        received = self._peer_received_at
        return received is not None and now - received <= self._timeout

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
        if not self.peer_fresh(now):
            self._peer_fresh_since = now
        self._peer_status = peer_status
        self._peer_received_at = now

        at = self._report_time(peer_status, now)
        if self._peer in peer_status.covering:
            self._peer_formation_report = (peer_status.mission_time, at)
            self._handed_back_pending = False
        own_mission = peer_status.covered_mission_time(self._own)
        if own_mission is not None:
            self._own_formation_report = (own_mission, at)
        return True

    @staticmethod
    def _report_time(status: PeerStatus, received_at: float) -> float:
        stamp = status.stamp
        if _finite(stamp) and stamp <= received_at:
            return float(stamp)
        return received_at

    def peer_mission_time(self, now: float) -> float | None:
        """Mission time of the peer's formation now while covering it [s], else None.

        :param now: current time [s; node clock].
        """
        if self._cover_start_time is None or self._cover_start_mission is None:
            return None
        return self._cover_start_mission + (now - self._cover_start_time)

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

        # Frozen for longer than the timeout: the peer may have taken over; listen again.
        if self._last_update is not None and now - self._last_update > self._timeout:
            gap = now - self._last_update
            if self._own_state == OWN_ACTIVE:
                transitions.append(Transition(KIND_SUSPEND, self._own, now, None,
                                              f"no update for {gap:.3f} s"))
            if self._covering:
                transitions.append(Transition(KIND_SUSPEND, self._peer, now, None,
                                              f"no update for {gap:.3f} s"))
                self._stop_covering(self._last_update, pending=True)
            self._own_state = OWN_LISTENING
            self._listen_start = now
        if self._listen_start is None:
            self._listen_start = now
        self._last_update = now

        fresh = self.peer_fresh(now)
        status = self._peer_status
        peer_lists_own = fresh and status is not None and self._own in status.covering
        peer_lists_peer = fresh and status is not None and self._peer in status.covering

        # Peer's formation first: a hand-back or yield never depends on the own state.
        if self._covering:
            if peer_lists_peer:
                transitions.append(Transition(KIND_YIELD, self._peer, now, None,
                                              f"{status.station if status else 'peer'} "
                                              f"commands formation {self._peer}"))
                self._stop_covering(now, pending=False)
            elif (fresh and self._peer_fresh_since is not None
                  and now - self._peer_fresh_since >= self._hold):
                transitions.append(Transition(
                    KIND_HANDBACK, self._peer, now, None,
                    f"peer fresh for {now - self._peer_fresh_since:.3f} s and ready"))
                self._stop_covering(now, pending=True)

        # Own formation.
        grace = self._grace if self._discovered else self._discovery_grace
        if self._own_state == OWN_LISTENING and now - self._listen_start >= grace:
            self._discovered = True
            if peer_lists_own:
                self._own_state = OWN_STANDBY
            else:
                transitions.append(self._resume_own(now, "startup grace over"))
        elif self._own_state == OWN_STANDBY and not peer_lists_own:
            why = ("peer no longer covers it" if fresh else "peer heartbeat stale")
            transitions.append(self._resume_own(now, why))

        # Takeover of the peer's formation.
        if (not self._covering and self._own_state != OWN_LISTENING
                and status is not None and not fresh
                and self._peer_formation_report is not None
                and (self._peer in status.covering or self._handed_back_pending)):
            mission, at = self._peer_formation_report
            start_mission = mission + (now - at)
            self._covering = True
            self._cover_start_time = now
            self._cover_start_mission = start_mission
            self._handed_back_pending = False
            age = now - (self._peer_received_at if self._peer_received_at is not None else now)
            transitions.append(Transition(KIND_TAKEOVER, self._peer, now, start_mission,
                                          f"peer heartbeat stale ({age:.3f} s)"))

        if self._own_state == OWN_ACTIVE:
            # The owner commands its formation: a peer's report for it is obsolete.
            self._own_formation_report = None
        return self._decision(now, fresh, tuple(transitions))

    def _resume_own(self, now: float, why: str) -> Transition:
        self._own_state = OWN_ACTIVE
        report = self._own_formation_report
        self._own_formation_report = None
        if report is None:
            return Transition(KIND_START, self._own, now, None, why)
        mission, at = report
        return Transition(KIND_RESUME, self._own, now, mission + (now - at), why)

    def _stop_covering(self, at: float, *, pending: bool) -> None:
        """Stop covering the peer's formation; ``at`` is the last time it was commanded."""
        mission = self.peer_mission_time(at)
        if pending and mission is not None:
            # Handed back, not yet taken: the newest knowledge of the peer formation's
            # mission clock is this station's own.
            self._peer_formation_report = (mission, at)
        self._covering = False
        self._cover_start_time = None
        self._cover_start_mission = None
        self._handed_back_pending = pending

    def _decision(self, now: float, fresh: bool, transitions: tuple[Transition, ...]) -> Decision:
        commands: list[int] = []
        if self._own_state == OWN_ACTIVE:
            commands.append(self._own)
        if self._covering:
            commands.append(self._peer)
        if self._own_state == OWN_LISTENING:
            note = f"listening: formation {self._own} not commanded yet"
        elif self._own_state == OWN_STANDBY:
            note = f"standby: ready to resume formation {self._own}"
        else:
            note = f"commanding formation {self._own}"
        if self._covering:
            note += f"; covering formation {self._peer}"
        if transitions:
            note += " (" + ", ".join(f"{t.kind} {t.formation}" for t in transitions) + ")"
        return Decision(
            commands=tuple(sorted(commands)),
            own_state=self._own_state,
            covering_peer=self._covering,
            peer_mission_time=self.peer_mission_time(now),
            peer_fresh=fresh,
            ready=self._own_state == OWN_STANDBY,
            note=note,
            transitions=transitions,
        )
