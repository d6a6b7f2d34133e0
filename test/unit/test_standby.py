"""Behaviour of the ground stations' hot-standby arbitration (paper, Section 2).

Most tests run two :class:`StandbyArbiter` in a time-stepped loop on an integer
millisecond grid: each station updates and publishes its heartbeat at 10 Hz (the
second station half a period late), heartbeats arrive one period (0.1 s) later,
and the invariant "no formation is commanded by two stations" is asserted at every
millisecond step. Mission clocks: a station that ``start``s its own formation counts
from its own start, so a restarted station that failed to resume the mission time
would be caught. Tolerances: takeover within ``heartbeat_timeout`` + one period of
the last heartbeat received; mission time exact to 1e-9 s under the shared clock
(the requirement is one period, 0.1 s).
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field

import pytest

from qf_ground_station.standby import (
    OwnState,
    PeerStatus,
    StandbyArbiter,
    TransitionKind,
)

PERIOD_MS = 100  # heartbeat and update period [ms]
TIMEOUT = 0.3  # heartbeat_timeout [s]
HOLD = 1.0  # handback_hold [s]
MISSION_TOL = 1e-9  # [s]


def status(formation: int, covering: tuple[int, ...] = (), stamp: float = 0.0,
           mission_time: float = 0.0, covering_mission_time: tuple[float, ...] | None = None,
           ) -> PeerStatus:
    cmt = covering_mission_time if covering_mission_time is not None else tuple(
        stamp for _ in covering)
    return PeerStatus(station=f"formation{formation}/ground_station", formation=formation,
                      covering=covering, mission_time=mission_time, covering_mission_time=cmt,
                      commanded_altitude=10.0, covering_altitude=tuple(10.0 for _ in covering),
                      stamp=stamp)


# -- harness ------------------------------------------------------------------------

@dataclass
class Station:
    """One simulated ground station around an arbiter."""

    own: int
    peer: int
    offset_ms: int
    started_ms: int
    arbiter: StandbyArbiter
    # formation -> (mission time at t0 [s], t0 [s])
    clocks: dict[int, tuple[float, float]] = field(default_factory=dict)
    commands: tuple[int, ...] = ()
    own_state: str = OwnState.LISTENING
    last_update_ms: int | None = None
    transitions: list[tuple[float, str, int, float | None]] = field(default_factory=list)

    def mission_time(self, formation: int, t: float) -> float:
        m0, t0 = self.clocks[formation]
        return m0 + (t - t0)


class TwoStations:
    """Two stations exchanging heartbeats; kill, restart and freeze them at will."""

    def __init__(self, delay_ms: int = PERIOD_MS, offsets_ms: tuple[int, int] = (0, 50),
                 delay_fn=None) -> None:
        self.delay_ms = delay_ms
        self.delay_fn = delay_fn
        self.offsets = {1: offsets_ms[0], 2: offsets_ms[1]}
        self.stations: dict[int, Station | None] = {1: None, 2: None}
        self.frozen: set[int] = set()
        self.catch_up: set[int] = set()
        self.inbox: dict[int, list[tuple[int, PeerStatus]]] = {1: [], 2: []}
        self.now_ms = 0
        # formation -> list of (t, station own, mission time) while commanded
        self.log: dict[int, list[tuple[float, int, float]]] = {1: [], 2: []}

    def start(self, own: int) -> None:
        peer = 2 if own == 1 else 1
        self.stations[own] = Station(own, peer, self.offsets[own], self.now_ms,
                                     StandbyArbiter(own, peer, TIMEOUT, handback_hold=HOLD))
        self.inbox[own] = []

    def kill(self, own: int) -> None:
        self.stations[own] = None
        self.inbox[own] = []
        self.frozen.discard(own)

    def freeze(self, own: int) -> None:
        """Stop the station's timers; messages queue up for it."""
        self.frozen.add(own)

    def thaw(self, own: int) -> None:
        """Resume the station: like a node's timer catching up, it updates at once."""
        self.frozen.discard(own)
        self.catch_up.add(own)

    def commands(self, own: int) -> tuple[int, ...]:
        """What the station commands now: a node publishes commands only from a
        decision made within the last period (it calls update() before publishing)."""
        st = self.stations[own]
        if st is None or own in self.frozen or st.last_update_ms is None:
            return ()
        return st.commands if self.now_ms - st.last_update_ms <= PERIOD_MS else ()

    def step(self) -> None:
        t_ms = self.now_ms
        t = t_ms / 1000.0
        for own, st in self.stations.items():
            if st is None or own in self.frozen:
                continue
            due = [m for m in self.inbox[own] if m[0] <= t_ms]
            self.inbox[own] = [m for m in self.inbox[own] if m[0] > t_ms]
            for _, msg in sorted(due, key=lambda m: m[0]):
                st.arbiter.on_peer_status(msg, t)
            if (t_ms - st.offset_ms) % PERIOD_MS == 0 or own in self.catch_up:
                self.catch_up.discard(own)
                self._update(st, t)
        a, b = set(self.commands(1)), set(self.commands(2))
        assert not a & b, f"t={t:.3f}: both stations command formation(s) {sorted(a & b)}"
        for own in (1, 2):
            st = self.stations[own]
            for f in self.commands(own):
                assert st is not None
                self.log[f].append((t, own, st.mission_time(f, t)))
        self.now_ms += 1

    def _update(self, st: Station, t: float) -> None:
        decision = st.arbiter.update(t)
        st.last_update_ms = round(t * 1000)
        for tr in decision.transitions:
            st.transitions.append((t, tr.kind, tr.formation, tr.mission_time))
            if tr.kind == TransitionKind.START:
                st.clocks[tr.formation] = (t - st.started_ms / 1000.0, t)  # own mission clock
            elif tr.kind in (TransitionKind.RESUME, TransitionKind.TAKEOVER):
                assert tr.mission_time is not None
                st.clocks[tr.formation] = (tr.mission_time, t)
            else:
                st.clocks.pop(tr.formation, None)
        st.commands = decision.commands
        st.own_state = decision.own_state
        msg = PeerStatus(
            station=f"formation{st.own}/ground_station", formation=st.own,
            covering=decision.commands,
            mission_time=st.mission_time(st.own, t) if st.own in decision.commands else 0.0,
            covering_mission_time=tuple(st.mission_time(f, t) for f in decision.commands),
            commanded_altitude=10.0, covering_altitude=tuple(10.0 for _ in decision.commands),
            stamp=t)
        delay = self.delay_fn() if self.delay_fn else self.delay_ms
        self.inbox[st.peer].append((round(t * 1000) + delay, msg))

    def run_until(self, t: float) -> None:
        while self.now_ms < round(t * 1000):
            self.step()

    def owner_of(self, formation: int) -> int | None:
        owners = [own for own in (1, 2) if formation in self.commands(own)]
        return owners[0] if owners else None

    def first(self, own: int, kind: str, formation: int, after: float = 0.0):
        st = self.stations[own]
        assert st is not None
        return next(tr for tr in st.transitions if tr[1] == kind and tr[2] == formation
                    and tr[0] >= after)

    def gaps(self, formation: int, after: float) -> list[float]:
        """Lengths of the intervals after ``after`` when ``formation`` was uncommanded [s]."""
        times = [t for t, _, _ in self.log[formation] if t >= after]
        return [round(b - a, 9) for a, b in zip(times, times[1:], strict=False) if b - a > 0.0015]


def assert_mission_time_continuous(sim: TwoStations, formation: int) -> None:
    """Every station commanding ``formation`` used the one mission clock m(t) = t."""
    for t, _, m in sim.log[formation]:
        assert m == pytest.approx(t, abs=MISSION_TOL), (formation, t, m)


# -- constructor and message validation ---------------------------------------------

@pytest.mark.parametrize("kwargs, field_name", [
    ({"own_formation": 0, "peer_formation": 2}, "own_formation"),
    ({"own_formation": 1, "peer_formation": 1}, "peer_formation"),
    ({"own_formation": 1, "peer_formation": 2, "heartbeat_timeout": 0.0}, "heartbeat_timeout"),
    ({"own_formation": 1, "peer_formation": 2, "handback_hold": -1.0}, "handback_hold"),
    ({"own_formation": 1, "peer_formation": 2, "startup_grace": float("nan")}, "startup_grace"),
])
def test_arbiter_rejects_bad_parameters_naming_them(kwargs, field_name):
    with pytest.raises(ValueError, match=field_name):
        StandbyArbiter(**kwargs)


def test_peer_status_rejects_mismatched_covering_lengths():
    with pytest.raises(ValueError, match="covering_mission_time"):
        status(2, covering=(2,), covering_mission_time=())
    with pytest.raises(ValueError, match="covering_altitude"):
        PeerStatus("s", 2, (2,), 0.0, (0.0,), 10.0, (10.0, 11.0), 0.0)


def test_heartbeat_of_another_formation_or_out_of_order_is_ignored():
    arb = StandbyArbiter(1, 2)
    assert not arb.on_peer_status(status(1, stamp=1.0), 1.0)
    assert arb.on_peer_status(status(2, (2,), stamp=1.0), 1.0)
    assert not arb.on_peer_status(status(2, (2,), stamp=0.9), 1.05)
    assert not arb.on_peer_status(status(2, (2,), stamp=1.0), 1.05)
    assert arb.latest_peer_status.stamp == 1.0


# -- single-station behaviour -------------------------------------------------------

def test_station_that_never_hears_a_peer_commands_its_own_formation_after_startup_grace():
    arb = StandbyArbiter(1, 2)
    decisions = {round(k * 0.1, 9): arb.update(round(k * 0.1, 9)) for k in range(20)}
    assert decisions[0.0].commands == () and decisions[0.0].own_state == OwnState.LISTENING
    assert decisions[0.2].commands == ()
    d = decisions[0.3]
    assert d.commands == (1,) and d.own_state == OwnState.ACTIVE
    assert [(t.kind, t.formation, t.mission_time) for t in d.transitions] == [
        (TransitionKind.START, 1, None)]
    # A peer never heard from is never taken over.
    assert all(2 not in decisions[t].commands for t in decisions)


def test_returning_owner_stays_in_standby_while_the_peer_covers_its_formation():
    arb = StandbyArbiter(1, 2)
    for k in range(40):
        t = round(k * 0.1, 9)
        arb.on_peer_status(status(2, (1, 2), stamp=t), t)
        d = arb.update(t)
        assert 1 not in d.commands
    assert d.own_state == OwnState.STANDBY and "ready" in d.note


def test_owner_resumes_from_the_coverers_last_mission_time_when_it_stops_listing_it():
    arb = StandbyArbiter(1, 2)
    for k in range(10):
        t = round(k * 0.1, 9)
        arb.on_peer_status(status(2, (1, 2), stamp=t, covering_mission_time=(100.0 + t, t)), t)
        arb.update(t)
    arb.on_peer_status(status(2, (2,), stamp=1.0), 1.05)  # hand-back heartbeat, 50 ms delay
    d = arb.update(1.1)
    (tr,) = d.transitions
    assert (tr.kind, tr.formation, d.commands) == (TransitionKind.RESUME, 1, (1,))
    assert tr.mission_time == pytest.approx(100.9 + 0.2, abs=MISSION_TOL)  # last report + elapsed


def test_covering_station_yields_at_once_when_the_owner_commands_its_formation():
    arb = StandbyArbiter(1, 2)
    arb.on_peer_status(status(2, (2,), stamp=0.0, mission_time=7.0), 0.0)
    arb.update(0.0)
    for k in range(1, 4):
        assert arb.update(round(k * 0.1, 9)).commands == ((1,) if k >= 3 else ())
    d = arb.update(0.4)
    assert d.commands == (1, 2)  # peer silent for 0.4 s > heartbeat_timeout: taken over
    assert [t.kind for t in d.transitions] == [TransitionKind.TAKEOVER]
    assert d.transitions[0].mission_time == pytest.approx(7.4, abs=MISSION_TOL)
    arb.on_peer_status(status(2, (2,), stamp=0.45), 0.45)  # it was alive after all
    d = arb.update(0.5)
    assert d.commands == (1,)
    assert [t.kind for t in d.transitions] == [TransitionKind.YIELD]


def test_frozen_station_stops_commanding_and_listens_again():
    arb = StandbyArbiter(1, 2)
    for k in range(5):
        arb.update(round(k * 0.1, 9))
    assert arb.update(0.5).commands == (1,)
    d = arb.update(1.5)  # no update for 1 s
    assert d.commands == () and d.own_state == OwnState.LISTENING
    assert [(t.kind, t.formation) for t in d.transitions] == [(TransitionKind.SUSPEND, 1)]
    assert arb.update(1.6).commands == () and arb.update(1.7).commands == ()
    assert arb.update(1.8).commands == (1,)


# -- two stations -------------------------------------------------------------------

def test_both_stations_starting_together_command_their_own_formations():
    sim = TwoStations()
    sim.start(1)
    sim.start(2)
    sim.run_until(2.0)
    assert sim.commands(1) == (1,) and sim.commands(2) == (2,)
    assert sim.first(1, TransitionKind.START, 1)[0] == pytest.approx(0.3)
    assert sim.first(2, TransitionKind.START, 2)[0] == pytest.approx(0.35)


def test_standby_takes_over_within_heartbeat_timeout_plus_one_period():
    sim = TwoStations()
    sim.start(1)
    sim.start(2)
    sim.run_until(3.0)
    last_received = 3.0  # station 1's heartbeat of 2.9 s, delivered one period later
    sim.kill(1)
    sim.run_until(4.0)
    t, _, _, mission = sim.first(2, TransitionKind.TAKEOVER, 1)
    assert TIMEOUT < t - last_received <= TIMEOUT + PERIOD_MS / 1000.0
    # Continuity: last reported mission time (2.9 s at 2.9 s) plus the elapsed time.
    assert mission == pytest.approx(t, abs=MISSION_TOL)
    assert sim.commands(2) == (1, 2)
    assert_mission_time_continuous(sim, 1)


def test_peer_death_and_return_hands_back_without_overlap():
    sim = TwoStations()
    sim.start(1)
    sim.start(2)
    sim.run_until(3.0)
    sim.kill(1)
    sim.run_until(6.0)
    sim.start(1)  # restarted station 1 listens, then waits in standby
    sim.run_until(6.6)
    assert sim.stations[1].own_state == OwnState.STANDBY
    assert sim.commands(1) == () and sim.commands(2) == (1, 2)
    sim.run_until(9.0)

    handback_t = sim.first(2, TransitionKind.HANDBACK, 1)[0]
    resume_t, _, _, resume_mission = sim.first(1, TransitionKind.RESUME, 1)
    # The owner's heartbeats reach station 2 from 6.1 s; hand-back after HOLD.
    assert handback_t == pytest.approx(6.1 + HOLD + 0.05, abs=1e-9)
    # Resume strictly after the hand-back, within one delay plus one period.
    assert 0.0 < resume_t - handback_t <= 0.2 + 1e-9
    assert resume_mission == pytest.approx(resume_t, abs=MISSION_TOL)
    assert sim.gaps(1, after=6.0) and max(sim.gaps(1, after=6.0)) <= 0.2 + 1e-9
    assert sim.commands(1) == (1,) and sim.commands(2) == (2,)
    assert_mission_time_continuous(sim, 1)
    assert_mission_time_continuous(sim, 2)


def test_coverer_dying_while_owner_waits_in_standby_gives_both_formations_to_the_owner():
    sim = TwoStations()
    sim.start(1)
    sim.start(2)
    sim.run_until(2.0)
    sim.kill(1)
    sim.run_until(4.0)
    sim.start(1)
    sim.run_until(4.5)  # station 1 in standby, station 2 still covering
    assert sim.stations[1].own_state == OwnState.STANDBY
    sim.kill(2)
    sim.run_until(6.0)
    assert sim.commands(1) == (1, 2)
    sim.start(2)
    sim.run_until(9.0)
    assert sim.commands(1) == (1,) and sim.commands(2) == (2,)
    assert_mission_time_continuous(sim, 1)
    assert_mission_time_continuous(sim, 2)


def test_owner_dying_right_after_a_hand_back_is_covered_again():
    sim = TwoStations()
    sim.start(1)
    sim.start(2)
    sim.run_until(2.0)
    sim.kill(1)
    sim.run_until(4.0)
    sim.start(1)
    while not any(tr[1] == TransitionKind.HANDBACK for tr in sim.stations[2].transitions):
        sim.step()
    handback_t = sim.first(2, TransitionKind.HANDBACK, 1)[0]
    # Kill station 1 just after the hand-back, before it hears of it (one period later).
    sim.kill(1)
    assert sim.owner_of(1) is None
    sim.run_until(9.0)
    retake = sim.first(2, TransitionKind.TAKEOVER, 1, after=handback_t)
    assert sim.commands(2) == (1, 2)
    assert_mission_time_continuous(sim, 1)
    assert retake[0] - handback_t <= 0.2 + TIMEOUT + 0.1 + 1e-9


def test_frozen_station_is_covered_and_gets_its_formation_back_without_overlap():
    sim = TwoStations()
    sim.start(1)
    sim.start(2)
    sim.run_until(2.0)
    sim.freeze(1)
    sim.run_until(3.0)
    sim.thaw(1)
    sim.run_until(6.0)
    assert sim.commands(1) == (1,) and sim.commands(2) == (2,)
    kinds = [tr[1] for tr in sim.stations[1].transitions]
    assert kinds == [TransitionKind.START, TransitionKind.SUSPEND, TransitionKind.RESUME]
    assert_mission_time_continuous(sim, 1)


@pytest.mark.parametrize("seed", range(12))
def test_no_formation_is_ever_commanded_twice_under_random_deaths_restarts_and_freezes(seed):
    rng = random.Random(seed)
    sim = TwoStations(delay_fn=lambda: rng.randint(0, PERIOD_MS),
                      offsets_ms=(0, rng.randint(0, PERIOD_MS - 1)))
    sim.start(1)
    sim.start(2)
    t = 0.0
    while t < 60.0:
        t = round(t + rng.uniform(0.05, 2.5), 3)
        sim.run_until(t)
        own = rng.choice((1, 2))
        event = rng.random()
        if sim.stations[own] is None:
            sim.start(own)
        elif event < 0.4:
            sim.kill(own)
        elif event < 0.6:
            if own in sim.frozen:
                sim.thaw(own)
            else:
                sim.freeze(own)
    for own in sorted(sim.frozen):
        sim.thaw(own)
    for own in (1, 2):
        if sim.stations[own] is None:
            sim.start(own)
    sim.run_until(t + 4.0)  # both alive: every formation back with its owner
    assert sim.commands(1) == (1,) and sim.commands(2) == (2,)


def test_restarted_station_listens_for_the_discovery_grace_before_going_active() -> None:
    """A peer first heard after the startup grace but within the discovery grace still wins."""
    import dataclasses

    from qf_ground_station.standby import OwnState, PeerStatus, StandbyArbiter

    arbiter = StandbyArbiter(1, 2, 0.5, discovery_grace=3.0)
    for k in range(20):  # 2 s of silence: DDS has not matched the peer yet
        decision = arbiter.update(k * 0.1)
        assert 1 not in decision.commands
    covering = PeerStatus(station="formation2/ground_station", formation=2, covering=(1, 2),
                          mission_time=40.0, covering_mission_time=(40.0, 40.0),
                          commanded_altitude=10.0, covering_altitude=(16.0, 10.0), stamp=2.0)
    arbiter.on_peer_status(covering, 2.0)
    decision = arbiter.update(2.05)
    for k in range(1, 15):
        arbiter.on_peer_status(dataclasses.replace(covering, stamp=2.0 + k * 0.1), 2.0 + k * 0.1)
        decision = arbiter.update(2.05 + k * 0.1)
        assert 1 not in decision.commands, "went active while the peer covers its formation"
    assert decision.own_state == OwnState.STANDBY


def test_discovery_grace_shorter_than_the_startup_grace_is_refused() -> None:
    from qf_ground_station.standby import StandbyArbiter

    with pytest.raises(ValueError, match="discovery_grace"):
        StandbyArbiter(1, 2, 0.5, startup_grace=1.0, discovery_grace=0.5)
