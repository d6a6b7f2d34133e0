"""Behaviour of the agent's pure cores: restarts, nearest neighbour, one control period."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

import qf_model as dyn
from qf_agent.agent_core import MAX_STEP, AgentCore
from qf_agent.control import lqr_pi
from qf_agent.control.lqr_pi import make_controller
from qf_agent.control.restart import RestartingController
from qf_agent.failover.source_selection import Command
from qf_agent.guidance import GuidanceOutput
from qf_agent.neighbours import NearestNeighbour
from qf_agent.settings import AgentSettings
from qf_core.vocabulary import AgentMode, CommandSource, Scheme

MASS = 2.0
MOTORS_OFF = (-MASS * 9.81, 0.0, 0.0, 0.0)


def hover_at(x: float, y: float, z: float) -> np.ndarray:
    state = np.zeros(dyn.N_STATES)
    state[[dyn.X, dyn.Y, dyn.Z]] = (x, y, z)
    return state


def restarting() -> RestartingController:
    law = make_controller("servo", dyn.linear_model(dyn.QuadcopterParameters(mass=MASS)))
    return RestartingController(law, MOTORS_OFF)


def command(seq: int, stamp: float, position: tuple[float, float, float] = (0.0, 0.0, 10.0),
            station: str = "formation1/ground_station") -> Command:
    return Command(station=station, seq=seq, phase="join", mission_time=stamp,
                   position=position, yaw=0.0, stamp=stamp)


@pytest.mark.parametrize("scheme", list(Scheme))
def test_an_agent_checks_the_plant_matrices_of_its_design_once(
        scheme: Scheme, monkeypatch: pytest.MonkeyPatch) -> None:
    checked = []
    check = lqr_pi.check_plant_matrices

    def counted(plant: lqr_pi.PlantMatrices) -> tuple[np.ndarray, ...]:
        checked.append(plant)
        return check(plant)

    monkeypatch.setattr(lqr_pi, "check_plant_matrices", counted)
    core = AgentCore(AgentSettings(scheme=scheme, feedforward=True, actuator_guard=True))
    assert len(checked) == 1  # the design, its sampled stability and its restarts: one check
    assert core.controller.running is False and core.stability.design_holds


# -- restarts ---------------------------------------------------------------------------

def test_first_period_after_a_start_is_bumpless_whatever_the_reference() -> None:
    loop = restarting()
    state = hover_at(0.0, 0.0, 10.0)
    control = loop.step(state, np.array([30.0, -20.0, 25.0, 1.0]), AgentMode.TRACKING)
    assert control is not None
    assert_allclose(control, np.zeros(4), atol=1e-9)
    assert loop.running


def test_re_entry_after_holding_off_resets_the_integrators_bumplessly() -> None:
    loop = restarting()
    state, far = hover_at(0.0, 0.0, 10.0), np.array([10.0, 0.0, 10.0, 0.0])
    for _ in range(50):
        loop.step(state, far, AgentMode.TRACKING)
    assert np.linalg.norm(loop.controller.integrated_error) > 0.1
    assert loop.step(state, None, AgentMode.WAITING) is None
    assert not loop.running and loop.reference_output is None
    again = loop.step(hover_at(3.0, 1.0, 12.0), far, AgentMode.TRACKING)
    assert again is not None
    assert_allclose(again, np.zeros(4), atol=1e-9)


def test_landed_sends_motors_off() -> None:
    loop = restarting()
    control = loop.step(hover_at(0.0, 0.0, 0.0), None, AgentMode.LANDED)
    assert control is not None
    assert_allclose(control, MOTORS_OFF)


def test_a_refused_period_stops_the_law_until_the_next_restart() -> None:
    loop = restarting()
    state = hover_at(0.0, 0.0, 10.0)
    loop.step(state, np.array([0.0, 0.0, 10.0, 0.0]), AgentMode.TRACKING)
    with pytest.raises(ValueError, match="r must be finite"):
        loop.step(state, np.array([0.0, np.nan, 10.0, 0.0]), AgentMode.TRACKING)
    assert not loop.running


def test_guidance_output_feeds_the_restart_core() -> None:
    out = GuidanceOutput(None, AgentMode.WAITING, None)
    assert restarting().step(hover_at(0.0, 0.0, 0.0), out.reference, out.mode) is None


# -- nearest neighbour ------------------------------------------------------------------

def test_nearest_fresh_neighbour_is_chosen_and_own_reports_are_ignored() -> None:
    neighbours = NearestNeighbour(own=1, timeout=1.0)
    neighbours.heard(1, (0.0, 0.0, 0.0), 0.0)
    neighbours.heard(2, (30.0, 40.0, 0.0), 0.0)
    neighbours.heard(3, (6.0, 8.0, 0.0), 0.0)
    assert neighbours.nearest((0.0, 0.0, 0.0), 0.5) == (3, 10.0)


def test_a_report_older_than_the_timeout_no_longer_counts() -> None:
    neighbours = NearestNeighbour(own=1, timeout=1.0)
    neighbours.heard(3, (6.0, 8.0, 0.0), 0.0)
    neighbours.heard(2, (30.0, 40.0, 0.0), 0.8)
    assert neighbours.nearest((0.0, 0.0, 0.0), 1.0) == (3, 10.0)  # exactly 1 s old: counts
    assert neighbours.nearest((0.0, 0.0, 0.0), 1.5) == (2, 50.0)
    agent, distance = neighbours.nearest((0.0, 0.0, 0.0), 2.0)
    assert agent == 0 and math.isnan(distance)


def test_on_equal_distances_the_first_heard_wins() -> None:
    neighbours = NearestNeighbour(own=4, timeout=2.0)
    neighbours.heard(6, (0.0, 5.0, 0.0), 0.0)
    neighbours.heard(5, (5.0, 0.0, 0.0), 0.0)
    assert neighbours.nearest((0.0, 0.0, 0.0), 0.0) == (6, 5.0)


def test_a_timeout_that_is_not_positive_is_refused() -> None:
    with pytest.raises(ValueError, match="neighbour timeout must be strictly positive"):
        NearestNeighbour(own=1, timeout=0.0)


# -- one control period -----------------------------------------------------------------

def core(**changes: object) -> AgentCore:
    return AgentCore(dataclasses.replace(AgentSettings(), **changes))  # type: ignore[arg-type]


def test_a_period_runs_only_on_odometry_it_has_not_used_yet() -> None:
    agent = core()
    assert agent.step(0.0) is None
    agent.on_odometry(hover_at(0.0, 0.0, 0.0), 1.0)
    assert agent.step(1.0) is not None
    assert agent.step(1.01) is None
    agent.on_odometry(hover_at(0.0, 0.0, 0.0), 1.02)
    assert agent.step(1.02) is not None


def test_a_direct_command_starts_tracking_with_a_bumpless_first_control() -> None:
    agent = core(formation_offset=(-10.0, 0.0, 0.0))
    agent.on_odometry(hover_at(-10.0, 0.0, 0.0), 0.0)
    agent.on_uplink(command(1, 0.0), 0.0)
    period = agent.step(0.0)
    assert period is not None and period.control is not None
    assert period.mode_change == (AgentMode.WAITING, AgentMode.TRACKING)
    assert period.switched is not None and period.switched.to_source == "ground_station"
    assert_allclose(period.control, np.zeros(4), atol=1e-9)
    report = agent.report(0.0)
    assert (report.mode, report.command_source) == ("tracking", CommandSource.GROUND_STATION)
    assert report.commanded_position == (-10.0, 0.0, 10.0)
    assert report.formation_error == (0.0, 0.0, -10.0)
    assert report.station == "formation1/ground_station" and report.phase == "join"


def test_a_late_period_integrates_the_time_that_went_by_up_to_the_longest_step() -> None:
    agent = core(formation_offset=(0.0, 0.0, 0.0))
    law = agent.controller.controller
    state = hover_at(2.0, 0.0, 0.0)
    agent.on_uplink(command(1, 0.0), 0.0)
    agent.on_odometry(state, 0.0)
    agent.step(0.0)  # the bumpless start
    error_rate = state[[dyn.X, dyn.Y, dyn.Z, dyn.PSI]] - [0.0, 0.0, 10.0, 0.0]  # y_q - r
    for now, elapsed in ((0.01, 0.01), (0.04, 0.03), (0.2, MAX_STEP)):
        agent.on_odometry(state, now)
        before = law.integrated_error
        agent.step(now)
        assert_allclose(law.integrated_error - before, error_rate * elapsed, atol=1e-12)


def test_the_controller_period_is_the_control_rate() -> None:
    assert core(control_rate=50.0).period == pytest.approx(0.02)


def test_a_direct_command_is_relayed_at_most_once_per_relay_period() -> None:
    agent = core(relay_rate=10.0)
    assert agent.on_uplink(command(1, 0.0), 0.0) is None  # no position yet
    agent.on_odometry(hover_at(1.0, 2.0, 3.0), 0.05)
    relayed = agent.on_uplink(command(2, 0.05), 0.05)
    assert relayed is not None
    assert_allclose(relayed, [1.0, 2.0, 3.0])
    assert agent.on_uplink(command(3, 0.1), 0.1) is None  # 50 ms later: not yet
    assert agent.on_uplink(command(4, 0.14), 0.14) is not None  # 90 % of 100 ms: due


def test_status_names_the_nearest_watched_agent() -> None:
    agent = core(agent=2)
    agent.on_odometry(hover_at(0.0, 0.0, 5.0), 0.4)
    agent.neighbours.heard(3, (0.0, 3.0, 9.0), 0.0)
    report = agent.report(0.5)
    assert (report.nearest_neighbour, report.nearest_neighbour_distance) == (3, 5.0)
    assert report.position == (0.0, 0.0, 5.0) and report.yaw == 0.0


def test_the_status_counts_refused_commands_per_reason() -> None:
    from qf_core.signing import UNSIGNED, Claim, Keyring, Signed, Signer

    station, signer = "formation1/ground_station", Signer(bytes(range(32)))
    core = AgentCore(AgentSettings(), (Signer(bytes(32)), Keyring({station: signer.public_key})))
    fields = {"seq": 1}
    claim = Claim(station, 5, 1, 100.0)

    def signed(signature: bytes) -> Signed:
        return Signed(station, "K", fields, signature, claim)

    assert core.gate.admit(signed(signer.sign("K", fields)), 100.0, "u") is None
    core.gate.admit(signed(UNSIGNED), 100.0, "u")
    core.gate.admit(signed(signer.sign("K", fields)), 100.0, "u")
    core.gate.admit(signed(bytes(64 * [1])), 100.0, "u")
    report = core.report(100.0)
    assert (report.refused_unsigned, report.refused_bad_signature, report.refused_replayed,
            report.refused_out_of_window) == (1, 1, 1, 0)


def test_lost_odometry_stops_relays_and_is_reported_until_it_is_back() -> None:
    agent = core(relay_rate=10.0, odometry_timeout=0.5, formation_offset=(0.0, 0.0, 0.0))
    agent.on_odometry(hover_at(1.0, 2.0, 10.0), 0.0)
    agent.on_uplink(command(1, 0.0), 0.0)
    assert agent.step(0.0) is not None and agent.controller.running
    assert agent.on_uplink(command(2, 0.4), 0.4) is not None  # fresh: relayed
    report = agent.report(0.4)
    assert not report.odometry_lost and report.odometry_age == pytest.approx(0.4)
    assert agent.on_uplink(command(3, 0.6), 0.6) is None  # 0.6 s old: stale, not relayed
    report = agent.report(0.6)
    assert report.odometry_lost and report.odometry_age == pytest.approx(0.6)
    assert all(math.isnan(v) for v in report.position)
    assert agent.step(0.6) is None  # nothing to control on: no control is sent
    assert agent.warning_lines(0.6)[0].startswith("quad1: odometry lost")
    assert agent.warning_lines(0.7) == []  # said once
    # a restarted plant, elsewhere and at rest: the law restarts bumplessly there
    agent.on_odometry(hover_at(5.0, 2.0, 8.0), 2.0)
    assert not agent.controller.running
    period = agent.step(2.0)
    assert period is not None and period.control is not None
    assert_allclose(period.control, np.zeros(4), atol=1e-9)
    assert agent.warning_lines(2.0) == ["quad1: odometry back"]
    assert not agent.report(2.0).odometry_lost


def test_no_odometry_yet_is_not_lost_odometry() -> None:
    report = core().report(10.0)
    assert not report.odometry_lost and math.isnan(report.odometry_age)
