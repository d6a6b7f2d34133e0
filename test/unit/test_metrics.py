"""Metrics of a recorded run (``qf_analysis``) against answers worked out by hand.

A small bag of known content is written with ``BagWriter`` and ``qf_typestore``
(:class:`synthetic_runs.SyntheticBag`): two formations of
one agent each, mission time 0 at bag time 1.0 s, phases join 0-20 s, track
20-40 s, hover 40-50 s (mission time; no mission file, so legs come from the
recorded phases). Closed forms and tolerances:

* join, z of quad1: first order z = 10 (1 - exp(-t/tau)), tau = 2 s, sampled at
  100 Hz: rise (10-90 %) = tau ln 9, settling (2 %) = tau ln 50, no overshoot;
  +-5 ms (linear interpolation between 10 ms samples).
* track, x of quad1: the command steps -10 -> -5 m at 20 s; the response is the
  unit step of zeta = 0.5, omega_n = 2 rad/s: overshoot = exp(-pi zeta /
  sqrt(1 - zeta^2)) = 16.30 % (+-0.01 %); rise and settling from root finding on
  the closed form (+-5 ms).
* hover, formation error of quad1 = (2 sin(2 pi t / 2 s), 0, 0) at 10 Hz over five
  whole periods: RMS = 2 / sqrt(2), max = 2 (1e-9).
* control: quad1 sends U = (3, 0, 0, 4) at jittered times from 1 s to 51 s:
  int ||U||^2 dt = 25 * 50 = 1250 exactly (trapezoid of a constant); quad4 sends a
  thrust 2 sin(2 pi t / 1 s) at 100 Hz over 50 periods: the trapezoid rule is
  exact for it, 2^2 * 50 / 2 = 100 (1e-6); peaks 5 and 2.
* quad4 hovers at (-10, 6, 10) m: the closest approach of quad1 is 6 m (1e-3 m).
* VL altitudes 10 m and 22 m -> 16 m: least separation 6 m (1e-9), also while the
  footprints (5 m margins) overlap, which they always do.
* failover: the switches and station takeovers written, with their delays (1e-6 s).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.optimize import brentq
from synthetic_runs import SyntheticBag

from qf_analysis.data import RunData
from qf_analysis.effort import control_energy, peak_norm
from qf_analysis.failover import source_switches
from qf_analysis.formation_error import error_stats, error_stats_by_phase
from qf_analysis.legs import legs_from_plan
from qf_analysis.loading import load_run
from qf_analysis.metrics import run_metrics
from qf_analysis.sampling import ALIGN_DT, resample
from qf_analysis.separation import IN_FLIGHT_ALTITUDE, formations_overlap, min_pairwise_distance
from qf_analysis.step_response import step_metrics
from qf_bag.errors import BagError
from qf_mission import load_mission

# --------------------------------------------------------------------------
# The known run
# --------------------------------------------------------------------------

OFFSET = 1.0          # bag time of mission time 0 [s]
JOIN_END, TRACK_END, END = 20.0, 40.0, 50.0  # mission time [s]
TAU = 2.0             # first-order time constant of the join climb [s]
Z_SLOT = 10.0         # commanded altitude of quad1 [m]
ZETA, WN = 0.5, 2.0   # second-order x response of the track step
X_BEFORE, X_AFTER = -10.0, -5.0  # commanded x of quad1 before/after the track step [m]
ERR_AMPLITUDE, ERR_PERIOD = 2.0, 2.0  # formation error of quad1 in hover [m], [s]
U1 = (3.0, 0.0, 0.0, 4.0)  # constant control of quad1, ||U|| = 5
U4_AMPLITUDE, U4_PERIOD = 2.0, 1.0  # thrust sinusoid of quad4 [N], [s]
P4 = (-10.0, 6.0, 10.0)  # quad4 hovers here [m]
S1, S2 = "formation1/ground_station", "formation2/ground_station"


def second_order_step(d: np.ndarray | float) -> Any:
    """Unit step response of omega_n^2 / (s^2 + 2 zeta omega_n s + omega_n^2) at time d >= 0."""
    d = np.maximum(np.asarray(d, dtype=float), 0.0)
    wd = WN * math.sqrt(1 - ZETA**2)
    return 1 - np.exp(-ZETA * WN * d) * (np.cos(wd * d)
                                         + ZETA / math.sqrt(1 - ZETA**2) * np.sin(wd * d))


def quad1_position(tau: float) -> tuple[float, float, float]:
    """Position of quad1 at mission time tau [m]."""
    if tau < 0:
        return (X_BEFORE, 0.0, 0.0)
    z = Z_SLOT * (1 - math.exp(-tau / TAU))
    x = X_BEFORE
    if tau >= JOIN_END:
        x += (X_AFTER - X_BEFORE) * float(second_order_step(tau - JOIN_END))
    return (x, 0.0, z)


def phase_at(tau: float) -> str:
    return "join" if tau < JOIN_END else "track" if tau < TRACK_END else "hover"


def vl2_z(tau: float) -> float:
    """VL altitude of formation 2: 22 m, down at 0.4 m/s from 30 s to 16 m at 45 s."""
    return 22.0 - 0.4 * min(max(tau - 30.0, 0.0), 15.0)


# quad1's uplink (20 Hz, index j = 20 tau): cut 29.3-35 s, station 1 dead 36-38 s,
# station 2 covers 38.05-45.25 s, station 1 again from 45.3 s
def quad1_uplink_station(j: int) -> str | None:
    if 0 <= j <= 586 or 700 <= j <= 719 or j >= 906:
        return S1
    if 761 <= j <= 905:
        return S2
    return None


RELAY_J = range(600, 700)  # relayed commands 30.0-34.95 s


def quad1_source(k: int) -> tuple[str, str, str]:
    """(source, station, mode) of quad1's status at tau = k / 10."""
    if k < 0:
        return ("none", "", "waiting")
    if k < 300 or 350 <= k < 365:
        return ("ground_station", S1, "tracking")
    if k < 350:
        return ("relay:quad3", S1, "tracking")
    if k < 381:
        return ("none", "", "holding")
    if k < 453:
        return ("ground_station", S2, "tracking")
    return ("ground_station", S1, "tracking")


def build_known_run(path: Path) -> Path:
    """Write the run described in the module docstring to ``path``."""
    b = SyntheticBag()
    rng = np.random.default_rng(7)
    # station heartbeats, 10 Hz (k = 10 tau); the first message of the bag is at t = 0
    for k in range(-10, 501):
        tau = k / 10
        mt = max(tau, 0.0)
        phase = "waiting" if tau < 0 else phase_at(tau)
        if k <= 360:
            b.heartbeat(1, tau + OFFSET, covering=[1], phase=phase, mission_time=mt,
                        altitude=Z_SLOT)
        elif 430 <= k <= 451:
            b.heartbeat(1, tau + OFFSET, covering=[], phase="standby", mission_time=mt,
                        altitude=Z_SLOT, note="ready")
        elif k >= 452:
            b.heartbeat(1, tau + OFFSET, covering=[1], phase=phase, mission_time=mt,
                        altitude=Z_SLOT, note="resumed")
        covering = [1, 2] if 380 <= k < 450 else [2]
        b.heartbeat(2, tau + OFFSET, covering=covering, phase=phase, mission_time=mt,
                    altitude=vl2_z(mt))
    # uplinks and virtual leaders, 20 Hz
    command_times: list[float] = []
    for j in range(0, 1001):
        tau = j / 20
        vl1 = (0.0, 0.0, Z_SLOT) if tau < JOIN_END else (X_AFTER - X_BEFORE, 0.0, Z_SLOT)
        station = quad1_uplink_station(j)
        if station is not None:
            b.uplink(1, 1, tau + OFFSET, mission_time=tau, phase=phase_at(tau), position=vl1,
                     station=station, seq=j)
            command_times.append(tau)
        if j in RELAY_J:
            command_times.append(tau)
        b.uplink(2, 4, tau + OFFSET, mission_time=tau, phase=phase_at(tau),
                 position=(0.0, 60.0, vl2_z(tau)), station=S2, seq=j, delay=0.002)
        b.leader(1, tau + OFFSET, vl1)
        b.leader(2, tau + OFFSET, (0.0, 60.0, vl2_z(tau)))
    command_times.sort()
    # status, 10 Hz, until 49.9 s
    for k in range(-5, 500):
        tau = k / 10
        source, station, mode = quad1_source(k)
        commanded = (X_BEFORE if tau < JOIN_END else X_AFTER, 0.0, Z_SLOT)
        position = quad1_position(tau)
        n_before = bisect.bisect_right(command_times, tau + 1e-9)
        last = command_times[n_before - 1] if n_before else math.nan
        age = tau - last if source != "none" else math.nan
        error = ((ERR_AMPLITUDE * math.sin(2 * math.pi * (k - 400) / (10 * ERR_PERIOD)), 0.0, 0.0)
                 if tau >= TRACK_END else None)
        b.status(1, 1, tau + OFFSET, scheme="servo", source=source, mode=mode, station=station,
                 phase=phase_at(tau) if source != "none" else "", command_age=age,
                 commanded=commanded, position=position, formation_error=error)
        source4 = "ground_station" if tau >= 0 else "none"
        b.status(2, 4, tau + OFFSET, scheme="model_following", source=source4,
                 mode="tracking" if tau >= 0 else "waiting", station=S2 if tau >= 0 else "",
                 phase=phase_at(tau) if tau >= 0 else "",
                 command_age=0.01 if tau >= 0 else math.nan, commanded=P4, position=P4)
    # odometry, 100 Hz, bag time 0.5-51 s
    for j in range(-50, 5001):
        tau = j / 100
        b.odom(1, 1, tau + OFFSET, quad1_position(tau), delay=0.003)
        b.odom(2, 4, tau + OFFSET, P4, delay=0.003)
    # control: quad1 constant at jittered times in [1, 51] s, quad4 a sinusoid at 100 Hz
    inner = np.sort(rng.uniform(OFFSET, OFFSET + END, size=4000))
    for t in np.concatenate([[OFFSET], inner, [OFFSET + END]]):
        b.control(1, 1, float(t), U1)
    for j in range(0, 5001):
        thrust = U4_AMPLITUDE * math.sin(2 * math.pi * j / (100 * U4_PERIOD))
        b.control(2, 4, OFFSET + j / 100, (thrust, 0, 0, 0))
    return b.write(path)


@pytest.fixture(scope="module")
def known(tmp_path_factory: pytest.TempPathFactory) -> tuple[RunData, dict[str, Any]]:
    bag = build_known_run(tmp_path_factory.mktemp("known") / "run")
    run = load_run(bag)
    return run, run_metrics(run)


# --------------------------------------------------------------------------
# Pure functions
# --------------------------------------------------------------------------

def _root(f: Callable[[float], float], a: float, b: float) -> float:
    return float(brentq(f, a, b, xtol=1e-12))


def _second_order_reference() -> tuple[float, float, float]:
    """(rise 10-90 %, overshoot %, settling 2 %) of the unit step, from the closed form."""
    s = second_order_step
    grid = np.arange(0.0, 20.0, 1e-3)
    t10 = _root(lambda d: float(s(d)) - 0.1, 0.0, grid[np.argmax(s(grid) >= 0.1)])
    t90 = _root(lambda d: float(s(d)) - 0.9, 0.0, grid[np.argmax(s(grid) >= 0.9)])
    overshoot = math.exp(-math.pi * ZETA / math.sqrt(1 - ZETA**2)) * 100
    outside = np.nonzero(np.abs(s(grid) - 1) > 0.02)[0][-1]
    a, b = grid[outside], grid[outside + 1]
    level = 1.02 if s(a) > 1 else 0.98
    settling = _root(lambda d: float(s(d)) - level, a, b)
    return t90 - t10, overshoot, settling


def test_first_order_step_has_closed_form_rise_and_settling() -> None:
    t = np.arange(0.0, 30.0, 0.01)
    y = 3.0 + 4.0 * (1 - np.exp(-t / TAU))
    m = step_metrics(t, y, 0.0, 3.0, 7.0)
    assert m.rise_time == pytest.approx(TAU * math.log(9), abs=5e-3)
    assert m.settling_time == pytest.approx(TAU * math.log(50), abs=5e-3)
    assert m.overshoot == 0.0


def test_second_order_step_has_the_textbook_overshoot() -> None:
    t = np.arange(-1.0, 20.0, 0.01)
    y = 2.0 - 3.0 * second_order_step(t)  # a downward step 2 -> -1 m
    rise, overshoot, settling = _second_order_reference()
    m = step_metrics(t, y, 0.0, 2.0, -1.0)
    assert m.overshoot == pytest.approx(overshoot, abs=1e-2)
    assert overshoot == pytest.approx(16.303, abs=1e-3)
    assert m.rise_time == pytest.approx(rise, abs=5e-3)
    assert m.settling_time == pytest.approx(settling, abs=5e-3)


def test_step_not_reached_or_not_settled_is_nan() -> None:
    t = np.arange(0.0, 5.0, 0.01)
    m = step_metrics(t, 0.5 * (1 - np.exp(-t)), 0.0, 0.0, 1.0)  # reaches only half
    assert math.isnan(m.rise_time) and math.isnan(m.settling_time)
    with pytest.raises(ValueError, match="non-zero command change"):
        step_metrics(t, t, 0.0, 1.0, 1.0)


def test_error_stats_of_a_sinusoid_over_whole_periods() -> None:
    k = np.arange(100)
    e = np.column_stack([2.0 * np.sin(2 * np.pi * k / 20), np.zeros(100), np.zeros(100)])
    st = error_stats(e)
    assert st.rms == pytest.approx(math.sqrt(2), abs=1e-12)
    assert st.max == pytest.approx(2.0, abs=1e-12)
    by_phase = error_stats_by_phase(["a"] * 50 + ["b"] * 50, e,
                                    ["tracking"] * 40 + ["waiting"] * 60)
    assert list(by_phase) == ["a"] and by_phase["a"].samples == 40


def test_control_energy_is_the_trapezoid_on_uneven_times() -> None:
    t = np.array([0.0, 0.1, 0.35, 1.0])
    u = np.array([[1.0, 0, 0, 0], [1.0, 0, 0, 0], [3.0, 0, 0, 4.0], [0.0, 0, 0, 0]])
    expected = 0.1 * 1 + 0.25 * (1 + 25) / 2 + 0.65 * 25 / 2
    assert control_energy(t, u) == pytest.approx(expected, abs=1e-12)
    assert peak_norm(u) == pytest.approx(5.0)


def test_empty_series_give_empty_answers() -> None:
    assert control_energy(np.zeros(0), np.zeros((0, 4))) == 0.0
    assert math.isnan(peak_norm(np.zeros((0, 4))))
    assert error_stats(np.zeros((0, 3))).samples == 0
    assert resample(np.arange(3.0), np.zeros(0), np.zeros((0, 3))).shape == (3, 3)
    assert math.isnan(min_pairwise_distance({1: (np.zeros(0), np.zeros((0, 3)))}).distance)


def test_switch_delay_comes_from_the_last_command_age() -> None:
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    switches = source_switches(t, ["none", "ground_station", "ground_station", "relay:quad2",
                                   "relay:quad2"], ["", "s1", "s1", "s1", "s1"],
                               np.array([np.nan, 0.01, 0.12, 0.0, 0.02]),
                                 agent=3, uplink_t=np.array([0.05, 0.08]))
    assert [(s.kind, s.from_source, s.to_source) for s in switches] == [
        ("first_command", "none", "ground_station"), ("failover", "ground_station", "relay:quad2")]
    assert switches[1].delay == pytest.approx(0.3 - (0.2 - 0.12))
    assert switches[1].uplink_silence == pytest.approx(0.3 - 0.08)


# --------------------------------------------------------------------------
# The known bag
# --------------------------------------------------------------------------

def test_load_run_reads_every_series(known: tuple[RunData, dict[str, Any]]) -> None:
    run, _ = known
    assert sorted(run.quads) == [1, 4]
    assert run.quads[1].formation == 1 and run.quads[4].scheme == "model_following"
    assert len(run.quads[1].odom.t) == 5051 and run.quads[1].odom.position.shape == (5051, 3)
    assert len(run.quads[4].control.t) == 5001 and run.quads[4].control.u.shape == (5001, 4)
    assert len(run.quads[1].status.t) == 505
    assert sorted(run.stations) == [1, 2] and sorted(run.leaders) == [1, 2]
    assert run.clocks[1].offset == pytest.approx(OFFSET, abs=1e-6)
    # from the uplink stamps, not the receive times
    assert run.clocks[2].offset == pytest.approx(OFFSET, abs=1e-6)
    assert run.mission is None and "mission.yaml" in run.mission_note


def test_phases_come_from_the_uplinks(known: tuple[RunData, dict[str, Any]]) -> None:
    _, m = known
    phases = [(p["phase"], p["start"], p["end"]) for p in m["formations"]["1"]["phases"]]
    assert phases == [("join", 0.0, 20.0), ("track", 20.0, 40.0), ("hover", 40.0, 50.0)]


def test_step_metrics_of_the_known_responses(known: tuple[RunData, dict[str, Any]]) -> None:
    _, m = known
    steps = {(s["agent"], s["phase"], s["axis"]): s for s in m["step_response"]}
    assert sorted(steps) == [(1, "join", "z"), (1, "track", "x")]
    join = steps[(1, "join", "z")]
    assert join["y_initial"] == pytest.approx(0.0, abs=1e-9) and join["y_final"] == Z_SLOT
    assert join["rise_time_s"] == pytest.approx(TAU * math.log(9), abs=5e-3)
    assert join["settling_time_s"] == pytest.approx(TAU * math.log(50), abs=5e-3)
    assert join["overshoot_pct"] == pytest.approx(0.0, abs=1e-9)
    track = steps[(1, "track", "x")]
    rise, overshoot, settling = _second_order_reference()
    assert (track["y_initial"], track["y_final"]) == (X_BEFORE, X_AFTER)
    assert track["t_step"] == pytest.approx(JOIN_END, abs=1e-9)
    assert track["overshoot_pct"] == pytest.approx(overshoot, abs=1e-2)
    assert track["rise_time_s"] == pytest.approx(rise, abs=5e-3)
    assert track["settling_time_s"] == pytest.approx(settling, abs=5e-3)


def test_formation_error_rms_per_phase(known: tuple[RunData, dict[str, Any]]) -> None:
    _, m = known
    rows = {(r["agent"], r["phase"]): r for r in m["formation_error"]["per_agent"]}
    hover = rows[(1, "hover")]
    assert hover["samples"] == 100
    assert hover["rms_m"] == pytest.approx(ERR_AMPLITUDE / math.sqrt(2), abs=1e-9)
    assert hover["max_m"] == pytest.approx(ERR_AMPLITUDE, abs=1e-9)
    assert rows[(4, "track")]["rms_m"] == pytest.approx(0.0, abs=1e-12)
    per_formation = {(r["formation"], r["phase"]): r
                     for r in m["formation_error"]["per_formation"]}
    assert per_formation[(1, "hover")]["rms_m"] == pytest.approx(ERR_AMPLITUDE / math.sqrt(2),
                                                                 abs=1e-9)


def test_control_effort_per_agent_and_scheme(known: tuple[RunData, dict[str, Any]]) -> None:
    _, m = known
    rows = {r["agent"]: r for r in m["control_effort"]["per_agent"]}
    assert rows[1]["integral_u2"] == pytest.approx(25.0 * END, rel=1e-9)
    assert rows[1]["peak_u"] == pytest.approx(5.0)
    assert rows[4]["integral_u2"] == pytest.approx(U4_AMPLITUDE**2 * END / 2, abs=1e-6)
    assert rows[4]["peak_u"] == pytest.approx(U4_AMPLITUDE, abs=1e-9)
    schemes = m["control_effort"]["per_scheme"]
    assert schemes["servo"]["integral_u2_mean"] == pytest.approx(25.0 * END, rel=1e-9)
    assert schemes["model_following"]["agents"] == [4]


def test_separation_in_space_and_altitude(known: tuple[RunData, dict[str, Any]]) -> None:
    _, m = known
    assert m["min_distance"]["agents"] == [1, 4]
    assert m["min_distance"]["distance_m"] == pytest.approx(6.0, abs=1e-3)
    in_flight = m["min_distance"]["in_flight"]
    assert in_flight["agents"] == [1, 4]
    assert in_flight["distance_m"] == pytest.approx(6.0, abs=1e-3)
    times = np.array([0.0, 1.0])
    parked = min_pairwise_distance({1: (times, np.array([[0, 0, 0.0], [0, 0, 0.0]])),
                                    2: (times, np.array([[3, 4, 0.0], [3, 4, 0.0]]))},
                                   min_altitude=IN_FLIGHT_ALTITUDE)
    # both on the ground: not in flight
    assert parked.agents is None and math.isnan(parked.distance)
    alt = m["altitude_separation"]
    assert alt["formations"] == [1, 2]
    assert alt["min_abs_m"] == pytest.approx(6.0, abs=1e-9)
    assert alt["mission_time"] >= 45.0 - ALIGN_DT
    # quad1 and quad4 are 6 m apart horizontally at most 11.2 m: their 5 m footprints always
    # overlap
    assert alt["while_overlapping"]["min_abs_m"] == pytest.approx(6.0, abs=1e-9)
    assert alt["required_m"] is None  # no mission file


def test_footprints_overlap_within_twice_the_margin() -> None:
    near = [np.array([[0.0, 0.0, 10.0], [0.0, 0.0, 10.0]])]
    far = [np.array([[9.0, 0.0, 0.0], [11.0, 0.0, 0.0]])]
    assert formations_overlap(near, far, margin=5.0).tolist() == [True, False]
    unknown = [np.array([[math.nan] * 3, [math.nan] * 3])]
    assert formations_overlap(near, unknown, margin=5.0).tolist() == [False, False]


def test_failover_switches_and_takeovers(known: tuple[RunData, dict[str, Any]]) -> None:
    _, m = known
    fo = m["failover"]
    assert fo["any"] is True
    quad1 = [s for s in fo["source_switches"] if s["agent"] == 1]
    got = [(round(s["mission_time"], 6), s["from_source"], s["to_source"], s["to_station"],
            s["kind"]) for s in quad1]
    assert got == [
        (0.0, "none", "ground_station", S1, "first_command"),
        (30.0, "ground_station", "relay:quad3", S1, "failover"),
        (35.0, "relay:quad3", "ground_station", S1, "failover"),
        (36.5, "ground_station", "none", "", "failover"),
        (38.1, "none", "ground_station", S2, "failover"),
        (45.3, "ground_station", "ground_station", S1, "failover"),
    ]
    delays = [s["delay_s"] for s in quad1]
    assert delays[0] is None and delays[4] is None
    assert delays[1] == pytest.approx(0.7, abs=1e-6)  # uplink cut after 29.3 s
    assert delays[2] == pytest.approx(0.1, abs=1e-6)  # last relay at 34.9 s
    assert delays[3] == pytest.approx(0.55, abs=1e-6)  # station 1 silent after 35.95 s
    # the last status with station 2 saw a command at 45.2 s
    assert delays[5] == pytest.approx(0.1, abs=1e-6)
    assert quad1[1]["uplink_silence_s"] == pytest.approx(0.7, abs=1e-6)
    assert quad1[3]["uplink_silence_s"] == pytest.approx(0.55, abs=1e-6)
    # station 2 sent until 45.25 s
    assert quad1[5]["uplink_silence_s"] == pytest.approx(0.05, abs=1e-6)
    changes = [(c["formation"], c["kind"], c["formations"], round(c["mission_time"], 6))
               for c in fo["station_changes"]]
    assert changes == [(1, "start", [1], -1.0), (2, "start", [2], -1.0),
                       (2, "takeover", [1], 38.0), (1, "suspend", [1], 43.0),
                       (2, "handback", [1], 45.0), (1, "resume", [1], 45.2)]
    takeover = fo["station_changes"][2]
    assert takeover["peer_silence_s"] == pytest.approx(2.0, abs=1e-6)


def test_load_run_refuses_what_is_not_a_bag(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="no such bag folder"):
        load_run(tmp_path / "missing")
    with pytest.raises(BagError, match="no metadata.yaml"):
        load_run(tmp_path)


def test_legs_from_the_plan_carry_the_speed_ramps_of_feedforward_track_legs() -> None:
    # The steady window of the tracking rows ends where the final ramp begins.
    missions = Path(__file__).resolve().parents[2] / 'missions'
    ramped = legs_from_plan(load_mission(missions / 'test_feedforward.yaml').formation(1))
    assert [(leg.phase, leg.blend) for leg in ramped] == [('join', 0.0), ('track', 2.0),
                                                          ('hover', 0.0)]
    paper = legs_from_plan(load_mission(missions / 'paper_scenario.yaml').formation(1))
    assert all(leg.blend == 0.0 for leg in paper)
