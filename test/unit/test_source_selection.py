"""Behaviour of the agent's command-source state machine (paper, Sections 2-3).

Times are seconds on a simulated node clock. The virtual leader (VL) moves along x
at ``VL_SPEED`` so that a jump of the reference would show as a jump in position.
Tolerances: times within one step of the test loop (``DT``); positions to 1e-9 m.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from qf_agent.failover.source_selection import (
    Command,
    Selection,
    SourceSelectionConfig,
    SourceSelector,
)
from qf_core.vocabulary import AgentMode, CommandSource, relay_source, relayer_of

STATION = "formation1/ground_station"
STANDBY = "formation2/ground_station"
COMMAND_PERIOD = 0.05  # 20 Hz ground-station commands [s]
DT = 0.01  # control period of the test loop [s]
VL_SPEED = 2.0  # [m/s] along world x
OWN = (0.0, 0.0, 10.0)  # agent position [m]
NEAR = (5.0, 0.0, 10.0)  # a neighbour 5 m away [m]
TIME_TOL = DT + 1e-9
POS_TOL = 1e-9


def vl_position(mission_time: float) -> tuple[float, float, float]:
    """Where the VL is at ``mission_time`` [m]."""
    return (VL_SPEED * mission_time, 0.0, 10.0)


def command(seq: int, station: str = STATION, stamp: float | None = None) -> Command:
    """The station's command number ``seq``, issued at ``seq * COMMAND_PERIOD``."""
    t = seq * COMMAND_PERIOD if stamp is None else stamp
    return Command(station=station, seq=seq, phase="track", mission_time=t,
                   position=vl_position(t), yaw=0.0, stamp=t)


def selector(**overrides: object) -> SourceSelector:
    params: dict[str, object] = {"neighbours": frozenset({2, 3})}
    params.update(overrides)
    return SourceSelector(SourceSelectionConfig(**params))  # type: ignore[arg-type]


def ticks(start: float, stop: float) -> list[float]:
    """Control instants in [start, stop) on the DT grid, free of float drift."""
    return [round(k * DT, 9) for k in range(round(start / DT), round(stop / DT))]


def run(sel: SourceSelector, start: float, stop: float, *,
        direct_up=lambda t: True, relays=lambda t: {2: NEAR},
        own=OWN) -> list[tuple[float, Selection]]:
    """Feed commands every COMMAND_PERIOD on the uplink (when ``direct_up``) and as
    relays from the agents in ``relays(t)`` (number -> position), select every DT."""
    out = []
    for t in ticks(start, stop):
        k = round(t / COMMAND_PERIOD, 9)
        if k == int(k):
            c = command(int(k))
            if direct_up(t):
                sel.on_direct(c, t)
            for agent, position in relays(t).items():
                sel.on_relay(agent, position, c, t)
        out.append((t, sel.select(t, own)))
    return out


def switches(history: list[tuple[float, Selection]]) -> list[tuple[float, str, str]]:
    return [(t, s.switched.from_source, s.switched.to_source)
            for t, s in history if s.switched is not None]


# -- configuration ------------------------------------------------------------------

@pytest.mark.parametrize("name", ["uplink_timeout", "relay_timeout", "relay_command_max_age",
                                  "delta", "land_timeout"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf])
def test_config_rejects_non_positive_or_non_finite_values_naming_the_field(name, value):
    with pytest.raises(ValueError, match=f"SourceSelectionConfig.{name}"):
        SourceSelectionConfig(**{name: value})


def test_config_rejects_negative_recover_hold_and_bad_neighbours():
    with pytest.raises(ValueError, match="SourceSelectionConfig.recover_hold"):
        SourceSelectionConfig(recover_hold=-0.1)
    with pytest.raises(ValueError, match="SourceSelectionConfig.neighbours"):
        SourceSelectionConfig(neighbours=frozenset({0, 2}))
    with pytest.raises(ValueError, match="SourceSelectionConfig.neighbours"):
        SourceSelectionConfig(neighbours=5)  # type: ignore[arg-type]


def test_config_defaults_and_neighbours_normalised_to_frozenset():
    cfg = SourceSelectionConfig(neighbours=[3, 2])  # type: ignore[arg-type]
    assert cfg.neighbours == frozenset({2, 3})
    assert (cfg.uplink_timeout, cfg.relay_timeout, cfg.relay_command_max_age, cfg.delta,
            cfg.recover_hold, cfg.land_timeout) == (0.25, 0.25, 0.5, 60.0, 0.5, 5.0)


def test_command_rejects_non_finite_position():
    with pytest.raises(ValueError, match="Command.position"):
        Command(STATION, 0, "track", 0.0, (0.0, math.nan, 1.0), 0.0, 0.0)


def test_wrong_shape_positions_raise_with_expected_and_found_shape():
    sel = selector()
    with pytest.raises(ValueError, match=r"own_position: expected shape \(3,\) but found \(2,\)"):
        sel.select(0.0, (0.0, 0.0))
    with pytest.raises(ValueError, match="relayer_position"):
        sel.on_relay(2, np.zeros(4), command(0), 0.0)


def test_relay_source_names_round_trip():
    assert relay_source(3) == "relay:quad3"
    assert relayer_of("relay:quad3") == 3
    assert relayer_of(CommandSource.GROUND_STATION) is None
    assert relayer_of(CommandSource.NONE) is None


# -- start-up and the uplink --------------------------------------------------------

def test_mode_is_waiting_with_no_command_before_any_command_arrived():
    sel = selector()
    s = sel.select(1.0, OWN)
    assert (s.source, s.mode, s.command, s.switched) == (
        CommandSource.NONE, AgentMode.WAITING, None, None)
    assert math.isnan(s.command_age)


def test_first_direct_command_is_used_at_once():
    sel = selector()
    sel.on_direct(command(0), 0.0)
    s = sel.select(0.0, OWN)
    assert (s.source, s.mode, s.command) == (
        CommandSource.GROUND_STATION, AgentMode.TRACKING, command(0))
    assert s.switched is not None
    assert (s.switched.from_source, s.switched.to_source, s.switched.at) == (
        CommandSource.NONE, CommandSource.GROUND_STATION, 0.0)


def test_duplicate_and_out_of_order_direct_commands_are_ignored():
    sel = selector()
    assert sel.on_direct(command(5), 0.25)
    assert not sel.on_direct(command(5), 0.26)
    assert not sel.on_direct(command(4), 0.27)
    assert sel.select(0.27, OWN).command == command(5)
    assert sel.on_direct(command(6), 0.30)


def test_duplicates_do_not_keep_a_dead_uplink_fresh():
    sel = selector(neighbours=frozenset())
    sel.on_direct(command(0), 0.0)
    sel.select(0.0, OWN)
    for t in ticks(0.01, 0.4):
        sel.on_direct(command(0), t)  # the same command again and again
    assert sel.select(0.26, OWN).source == CommandSource.NONE


def test_commands_of_a_standby_station_are_accepted_with_a_restarted_seq():
    sel = selector()
    sel.on_direct(command(100), 5.0)
    sel.select(5.0, OWN)
    takeover = command(0, station=STANDBY, stamp=5.05)
    assert sel.on_direct(takeover, 5.05)
    s = sel.select(5.05, OWN)
    assert (s.source, s.command, s.switched) == (CommandSource.GROUND_STATION, takeover, None)
    # A late command of the old station (stamped earlier) does not win it back.
    assert not sel.on_direct(command(99), 5.06)
    assert sel.on_direct(command(1, station=STANDBY, stamp=5.10), 5.10)
    assert sel.select(5.10, OWN).command.seq == 1


# -- failover to a relay and back ---------------------------------------------------

def test_uplink_is_left_for_a_relay_just_after_uplink_timeout():
    sel = selector()
    lost_after = 1.0
    history = run(sel, 0.0, 2.0, direct_up=lambda t: t < lost_after)
    last_direct = max(t for t in ticks(0.0, lost_after)
                      if round(t / COMMAND_PERIOD, 9).is_integer())
    (at, frm, to), = switches(history)[1:]
    assert (frm, to) == (CommandSource.GROUND_STATION, relay_source(2))
    assert 0.25 < at - last_direct <= 0.25 + TIME_TOL


def test_back_to_direct_after_recover_hold_of_continuous_commands():
    sel = selector()
    back_at = 1.5
    history = run(sel, 0.0, 3.0, direct_up=lambda t: t < 1.0 or t >= back_at)
    (_, _, to1), (at2, frm2, to2) = switches(history)[1:]
    assert to1 == relay_source(2)
    assert (frm2, to2) == (relay_source(2), CommandSource.GROUND_STATION)
    assert 0.5 <= at2 - back_at <= 0.5 + TIME_TOL


def test_flapping_uplink_faster_than_recover_hold_does_not_chatter():
    # 0.3 s up, 0.3 s down: each outage makes the uplink stale (> 0.25 s), each
    # up-phase is shorter than recover_hold (0.5 s).
    sel = selector()
    history = run(sel, 0.0, 6.0, direct_up=lambda t: t < 1.0 or int((t - 1.0) / 0.3) % 2 == 1)
    assert [(f, t) for _, f, t in switches(history)] == [
        (CommandSource.NONE, CommandSource.GROUND_STATION),
        (CommandSource.GROUND_STATION, relay_source(2))]


def test_gaps_shorter_than_uplink_timeout_keep_the_uplink():
    sel = selector()
    # Drop two of every three commands: 0.15 s gaps < uplink_timeout.
    history = run(sel, 0.0, 3.0, direct_up=lambda t: round(t / COMMAND_PERIOD) % 3 == 0)
    assert [to for _, _, to in switches(history)] == [CommandSource.GROUND_STATION]


def test_holding_without_relay_waits_recover_hold_before_using_the_uplink_again():
    sel = selector(neighbours=frozenset())
    history = run(sel, 0.0, 3.0, direct_up=lambda t: t < 1.0 or t >= 1.5, relays=lambda t: {})
    (_, _, _), (_, frm, to), (at, frm2, to2) = switches(history)
    assert (frm, to) == (CommandSource.GROUND_STATION, CommandSource.NONE)
    assert (frm2, to2) == (CommandSource.NONE, CommandSource.GROUND_STATION)
    assert 0.5 <= at - 1.5 <= 0.5 + TIME_TOL


def test_switch_carries_the_same_command_without_a_reference_jump():
    """Across both switches the command in use is the station's own command of that
    seq (the relay does not alter it), seq never decreases, and the commanded VL
    position between consecutive control periods moves no more than the VL itself
    did between the two commands' mission times (to POS_TOL)."""
    sel = selector()
    history = run(sel, 0.0, 4.0, direct_up=lambda t: t < 1.0 or t >= 1.6)
    assert [to for _, _, to in switches(history)] == [
        CommandSource.GROUND_STATION, relay_source(2), CommandSource.GROUND_STATION]
    previous = None
    for _, s in history:
        assert s.command is not None
        assert s.command == command(s.command.seq)  # the station's data, unaltered
        if previous is not None:
            assert s.command.station == previous.station
            assert s.command.seq >= previous.seq
            dx = np.subtract(s.command.position, previous.position)
            dt = s.command.mission_time - previous.mission_time
            assert np.linalg.norm(dx) <= VL_SPEED * dt + POS_TOL
            assert dt <= 0.25 + COMMAND_PERIOD + TIME_TOL  # at most the stale time plus one period
        previous = s.command


# -- relay acceptance ---------------------------------------------------------------

def _with_fresh_relay(relayed_by: int = 2, position=NEAR, cmd: Command | None = None,
                      now: float = 10.0, **config: object) -> tuple[SourceSelector, Selection]:
    sel = selector(**config)
    c = cmd if cmd is not None else command(200)
    sel.on_relay(relayed_by, position, c, now)
    return sel, sel.select(now, OWN)


def test_fresh_relay_from_a_neighbour_in_range_is_used_when_there_is_no_uplink():
    _, s = _with_fresh_relay()
    assert (s.source, s.mode, s.command) == (relay_source(2), AgentMode.TRACKING, command(200))
    assert s.relayer == 2


def test_relay_from_a_non_neighbour_is_refused():
    sel = selector(neighbours=frozenset({3}))
    assert not sel.on_relay(2, NEAR, command(200), 10.0)
    assert sel.select(10.0, OWN).source == CommandSource.NONE
    assert "not a configured neighbour" in sel.relay_refusal(2, 10.0, OWN)


@pytest.mark.parametrize("distance, accepted", [(59.9, True), (60.0, False), (80.0, False)])
def test_metric_neighbourhood_refuses_a_relayer_at_or_beyond_delta(distance, accepted):
    position = (OWN[0], OWN[1] + distance, OWN[2])
    sel, s = _with_fresh_relay(position=position, delta=60.0)
    assert (s.source == relay_source(2)) is accepted
    if not accepted:
        assert "out of range" in sel.relay_refusal(2, 10.0, OWN)


def test_relay_is_refused_when_own_position_is_unknown():
    sel = selector()
    sel.on_relay(2, NEAR, command(200), 10.0)
    assert sel.select(10.0, (math.nan, 0.0, 10.0)).source == CommandSource.NONE


def test_stale_relay_is_refused_after_relay_timeout():
    sel = selector()
    sel.on_relay(2, NEAR, command(200, stamp=10.0), 10.0)
    assert sel.select(10.0, OWN).source == relay_source(2)
    assert sel.select(10.25, OWN).source == relay_source(2)
    s = sel.select(10.26, OWN)
    assert s.source == CommandSource.NONE
    assert "relay stale" in s.switched.reason


def test_relay_of_a_stale_command_is_refused():
    # The relay message is brand new, but the command inside was issued 0.6 s ago.
    sel, s = _with_fresh_relay(cmd=command(200, stamp=9.4), now=10.0)
    assert s.source == CommandSource.NONE
    assert "relayed command stale" in sel.relay_refusal(2, 10.0, OWN)


def test_repeated_relays_of_one_command_stop_being_accepted_when_it_is_too_old():
    sel = selector()
    c = command(200, stamp=10.0)
    for t in ticks(10.0, 10.5 + DT):
        assert sel.on_relay(2, NEAR, c, t)
        assert sel.select(t, OWN).source == relay_source(2)
    sel.on_relay(2, NEAR, c, 10.51)
    assert sel.select(10.51, OWN).source == CommandSource.NONE


def test_relay_without_a_station_is_refused():
    sel = selector()
    bad = Command("", 1, "track", 10.0, vl_position(10.0), 0.0, 10.0)
    assert not sel.on_relay(2, NEAR, bad, 10.0)


def test_relay_older_than_the_command_in_use_is_refused():
    sel = selector()
    sel.on_direct(command(200), 10.0)
    sel.select(10.0, OWN)
    sel.on_relay(2, NEAR, command(199), 10.26)  # fresh message and command, but seq behind
    s = sel.select(10.26, OWN)
    assert s.source == CommandSource.NONE
    assert "older than the command in use" in sel.relay_refusal(2, 10.26, OWN)
    assert s.command == command(200)


def test_out_of_order_relays_are_ignored():
    sel = selector()
    assert sel.on_relay(2, NEAR, command(201), 10.0)
    assert not sel.on_relay(2, NEAR, command(200), 10.01)
    assert sel.select(10.01, OWN).command == command(201)


def test_freshest_relay_then_lowest_number_is_chosen():
    sel = selector()
    sel.on_relay(3, NEAR, command(201), 10.0)
    sel.on_relay(2, NEAR, command(200), 10.0)
    assert sel.select(10.0, OWN).source == relay_source(3)  # newest command

    sel = selector()
    sel.on_relay(3, NEAR, command(200), 10.0)
    sel.on_relay(2, NEAR, command(200), 10.0)
    assert sel.select(10.0, OWN).source == relay_source(2)  # tie: lowest number


def test_current_relayer_is_kept_while_acceptable_and_replaced_when_it_is_not():
    sel = selector()
    history = run(sel, 0.0, 3.0, direct_up=lambda t: False,
                  relays=lambda t: {2: NEAR, 3: NEAR} if t < 1.0 else
                  {2: (OWN[0], 61.0, OWN[2]) if t >= 2.0 else NEAR, 3: NEAR})
    # Both relay the same commands: quad2 (lowest number) first; quad3 only when
    # quad2 flies out of range at t = 2 s. Never back and forth.
    assert [(round(t, 2), to) for t, _, to in switches(history)] == [
        (0.0, relay_source(2)), (2.0, relay_source(3))]


def test_relayer_ahead_by_a_command_does_not_displace_the_current_relayer():
    sel = selector()
    sel.on_relay(2, NEAR, command(200), 10.0)
    assert sel.select(10.0, OWN).source == relay_source(2)
    sel.on_relay(3, NEAR, command(201), 10.05)
    sel.on_relay(2, NEAR, command(200), 10.05)
    assert sel.select(10.05, OWN).source == relay_source(2)


# -- holding and landing ------------------------------------------------------------

def test_holding_at_the_last_command_then_landing_after_land_timeout():
    sel = selector(neighbours=frozenset(), land_timeout=5.0)
    sel.on_direct(command(20), 1.0)
    sel.select(1.0, OWN)
    lost = sel.select(1.26, OWN)
    assert (lost.source, lost.mode, lost.command) == (
        CommandSource.NONE, AgentMode.HOLDING, command(20))
    assert lost.command_age == pytest.approx(0.26, abs=1e-9)
    assert sel.select(1.26 + 4.99, OWN).mode == AgentMode.HOLDING
    landing = sel.select(1.26 + 5.0, OWN)
    assert (landing.mode, landing.command, landing.switched) == (
        AgentMode.LANDING, command(20), None)


def test_a_source_returning_during_landing_resumes_tracking():
    sel = selector(land_timeout=1.0)
    sel.on_direct(command(20), 1.0)
    sel.select(1.0, OWN)
    assert sel.select(1.3, OWN).mode == AgentMode.HOLDING
    assert sel.select(2.4, OWN).mode == AgentMode.LANDING
    sel.on_relay(2, NEAR, command(48), 2.41)
    s = sel.select(2.41, OWN)
    assert (s.source, s.mode) == (relay_source(2), AgentMode.TRACKING)


# -- relaying -----------------------------------------------------------------------

def test_agent_relays_only_its_own_fresh_direct_command():
    sel = selector()
    assert not sel.should_relay(0.0)
    sel.on_relay(2, NEAR, command(1), 0.05)  # a relayed command is never relayed on
    assert sel.relay_command(0.05) is None
    sel.on_direct(command(2), 0.1)
    assert sel.should_relay(0.35) and sel.relay_command(0.35) == command(2)
    assert not sel.should_relay(0.36) and sel.relay_command(0.36) is None


# -- exactly one source -------------------------------------------------------------

def test_exactly_one_consistent_source_under_random_link_events():
    rng = random.Random(20240607)
    sel = selector(neighbours=frozenset({2, 3}))
    state = {"direct": True, 2: True, 3: True, "far3": False}
    previous_source = CommandSource.NONE
    last_direct: Command | None = None
    for t in ticks(0.0, 60.0):
        if rng.random() < 0.02:
            key = rng.choice(["direct", 2, 3, "far3"])
            state[key] = not state[key]
        k = round(t / COMMAND_PERIOD, 9)
        if k == int(k):
            c = command(int(k))
            if state["direct"]:
                sel.on_direct(c, t)
                last_direct = c
            if state[2]:
                sel.on_relay(2, NEAR, c, t)
            if state[3]:
                sel.on_relay(3, (0.0, 70.0 if state["far3"] else 1.0, 10.0), c, t)
        s = sel.select(t, OWN)
        assert s.source in {CommandSource.GROUND_STATION, CommandSource.NONE,
                            relay_source(2), relay_source(3)}
        assert (s.switched is not None) == (s.source != previous_source)
        if s.source == CommandSource.GROUND_STATION:
            assert s.command == last_direct and sel.direct_fresh(t)
        elif s.source == CommandSource.NONE:
            assert s.mode in {AgentMode.WAITING, AgentMode.HOLDING, AgentMode.LANDING}
        else:
            assert sel.relay_refusal(s.relayer, t, OWN) is None
            assert s.mode == AgentMode.TRACKING
        previous_source = s.source


def test_a_restarted_station_is_taken_back_despite_its_lower_seq() -> None:
    sel = selector()
    before = Command(station=STATION, seq=10**6, phase="track", mission_time=1.0,
                     position=vl_position(1.0), yaw=0.0, stamp=1.0, session=7)
    assert sel.on_direct(before, 1.0)
    sel.select(1.0, OWN)
    # the station restarts with a new session: seq counts from 1 again, stamped later
    after = Command(station=STATION, seq=1, phase="track", mission_time=2.0,
                    position=vl_position(2.0), yaw=0.0, stamp=2.0, session=8)
    assert sel.on_direct(after, 2.0)
    chosen = sel.select(2.0, OWN)
    assert chosen.source == "ground_station" and chosen.command == after
    # within the new session seq orders again
    assert not sel.on_direct(Command(station=STATION, seq=1, phase="track", mission_time=2.1,
                                     position=vl_position(2.1), yaw=0.0, stamp=2.1,
                                     session=8), 2.1)
