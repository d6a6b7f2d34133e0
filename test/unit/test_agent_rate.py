"""An agent that knows its rate: the rate it achieves, the period its law runs at, overrun.

The pure cores fly in a closed loop without ROS (the agent's core and the plant
simulator, as the nodes call them), with the agent's steps coming at a chosen rate
after a while: the nominal 100 Hz, a slower loop the law is re-discretised for, and a
loop below the minimum stable rate, where the agent says ``overrun``, holds and lands.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
import pytest
from numpy.testing import assert_allclose

import qf_model as dyn
from qf_agent.agent_core import AgentCore, AgentReport
from qf_agent.failover.source_selection import Command
from qf_agent.settings import AgentSettings
from qf_core.vocabulary import AgentMode
from qf_plant_sim.simulator import PlantSimulator

TICK = 0.01  # [s] the plant's step
SPEED = 2.0  # [m/s] of the virtual leader after MOVE_AT
MOVE_AT = 8.0  # [s]
SLOW_FROM = 12.0  # [s] the agent's steps come at the slower period from here
STATION = "formation1/ground_station"


@dataclass
class Flight:
    modes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    max_angular_rate: float = 0.0  # [rad/s] largest |θ̇|, |φ̇|, |ψ̇|
    reports: list[AgentReport] = field(default_factory=list)
    core: AgentCore | None = None
    state: np.ndarray = field(default_factory=lambda: np.zeros(dyn.N_STATES))


def fly(agent_period: float, until: float, odometry_gap: tuple[float, float] | None = None,
        **changes: object) -> Flight:
    """From the ground to 10 m, then along x; the agent steps every ``agent_period`` [s]
    from SLOW_FROM (every plant step before), on the latest odometry; none arrives
    during ``odometry_gap`` (start, end) [s]."""
    settings = dataclasses.replace(AgentSettings(), formation_offset=(0.0, 0.0, 0.0),
                                   **changes)  # type: ignore[arg-type]
    core = AgentCore(settings)
    sim = PlantSimulator(dyn.QuadcopterParameters(mass=settings.mass),
                         dyn.hover_state((0.0, 0.0, 0.0)))
    flight = Flight(core=core)
    held, next_step, k = np.zeros(dyn.N_CONTROLS), 0.0, 0
    core.on_odometry(sim.state, 0.0)
    while (t := k * TICK) < until:
        if k % 5 == 0:
            moving = t > MOVE_AT
            core.on_uplink(Command(station=STATION, seq=k, phase="track", mission_time=t,
                                   position=(SPEED * (t - MOVE_AT) if moving else 0.0, 0.0,
                                             10.0), yaw=0.0, stamp=t, session=1,
                                   velocity=(SPEED if moving else 0.0, 0.0, 0.0)), t)
        if t >= next_step - 1e-9:
            period = core.step(t)
            if period is not None:
                flight.warnings += period.log_lines(1)[0]
                held = held if period.control is None else period.control
            next_step = t + (agent_period if t >= SLOW_FROM else TICK)
        state = sim.advance(held, TICK)
        flight.max_angular_rate = max(flight.max_angular_rate,
                                      *np.abs(state[[dyn.THETA_DOT, dyn.PHI_DOT, dyn.PSI_DOT]]))
        k += 1
        if odometry_gap is None or not odometry_gap[0] <= k * TICK < odometry_gap[1]:
            core.on_odometry(state, k * TICK)
        report = core.report(k * TICK)
        flight.reports.append(report)
        if not flight.modes or flight.modes[-1] != report.mode:
            flight.modes.append(report.mode)
    flight.state = sim.state
    return flight


def test_at_its_design_rate_the_agent_is_never_in_overrun_and_keeps_its_design_period() -> None:
    flight = fly(TICK, 20.0)
    last = flight.reports[-1]
    assert flight.modes == [AgentMode.TRACKING] and not flight.warnings
    assert last.control_rate == pytest.approx(100.0) and last.law_period == 0.01
    assert 10.0 < last.min_stable_rate < 30.0
    assert flight.core is not None and "minimum stable rate" in flight.core.design_summary


def test_a_slower_loop_is_discretised_for_the_period_it_achieves() -> None:
    flight = fly(0.04, 16.0)  # 25 Hz: above the stable rate, not the design's 100 Hz
    last = flight.reports[-1]
    assert last.control_rate == pytest.approx(25.0, rel=0.02)
    assert last.law_period == pytest.approx(0.04, rel=0.1) and last.mode == AgentMode.TRACKING
    assert not flight.warnings and flight.max_angular_rate < 1.0
    assert np.linalg.norm(np.array(last.formation_error)) < 0.5


def test_a_retimed_law_integrates_the_time_each_slow_step_really_covers() -> None:
    core = AgentCore(dataclasses.replace(AgentSettings(), formation_offset=(0.0, 0.0, 0.0)))
    law = core.controller.controller
    state = dyn.hover_state((2.0, 0.0, 10.0))
    core.on_uplink(Command(station=STATION, seq=1, phase="join", mission_time=0.0,
                           position=(0.0, 0.0, 10.0), yaw=0.0, stamp=0.0), 0.0)
    for k in range(80):  # 50 Hz for 1.6 s
        core.on_odometry(state, 0.02 * k)
        before = law.integrated_error
        core.step(0.02 * k)
    assert law.period == pytest.approx(0.02, rel=0.1)
    # servo: e_y grows by (y_q − r) T_law per step, with T_law the achieved period
    assert_allclose(law.integrated_error - before, [2.0 * law.period, 0.0, 0.0, 0.0],
                    atol=1e-12)


def test_below_its_stable_rate_the_agent_says_overrun_holds_then_lands_upright() -> None:
    flight = fly(0.1, 40.0)  # 10 Hz, under the minimum stable rate of about 17 Hz
    assert flight.modes == [AgentMode.TRACKING, AgentMode.OVERRUN, AgentMode.LANDED]
    assert any("OVERRUN: control rate" in w for w in flight.warnings)
    assert any("landing" in w for w in flight.warnings)
    overrun = [r for r in flight.reports if r.mode == AgentMode.OVERRUN]
    assert overrun[0].control_rate < overrun[0].min_stable_rate
    assert overrun[-1].law_period == pytest.approx(0.1, rel=0.1)
    held = overrun[0].position  # it holds where it is when the overrun begins
    assert flight.state[dyn.Z] == 0.0  # landed, where it held
    assert math.dist(held[:2], flight.state[[dyn.X, dyn.Y]]) < 1.0
    assert flight.max_angular_rate < 2.0


def test_lost_odometry_is_not_mistaken_for_an_overrun() -> None:
    flight = fly(TICK, 20.0, odometry_gap=(14.0, 16.0))  # the plant silent for 2 s
    assert AgentMode.OVERRUN not in flight.modes and not any(
        "OVERRUN" in w for w in flight.warnings)
    assert math.isnan(flight.reports[int(16.2 / TICK)].control_rate)  # measured afresh
    assert flight.reports[-1].control_rate == pytest.approx(100.0)


def test_an_agent_in_overrun_on_the_ground_does_not_take_off_until_the_rate_is_back() -> None:
    core = AgentCore(dataclasses.replace(AgentSettings(), formation_offset=(0.0, 0.0, 0.0)))
    ground = dyn.hover_state((0.0, 0.0, 0.0))
    for k in range(20):  # 8 Hz on the ground, before any command
        core.on_odometry(ground, 0.125 * k)
        core.step(0.125 * k)
    assert core.report(2.5).mode == AgentMode.OVERRUN
    core.on_uplink(Command(station=STATION, seq=1, phase="join", mission_time=2.5,
                           position=(0.0, 0.0, 10.0), yaw=0.0, stamp=2.5), 2.5)
    for k in range(20):  # commanded up, still at 8 Hz: it stays on the ground
        t = 2.5 + 0.125 * k
        core.on_uplink(Command(station=STATION, seq=2 + k, phase="join", mission_time=t,
                               position=(0.0, 0.0, 10.0), yaw=0.0, stamp=t), t)
        core.on_odometry(ground, t)
        period = core.step(t)
        assert period is not None and period.control is None  # nothing to the motors
    kept = core.report(5.0)
    assert kept.mode == AgentMode.OVERRUN
    assert kept.commanded_position == (0.0, 0.0, 10.0)  # its slot, 10 m away: not arrived
    assert kept.formation_error == (0.0, 0.0, -10.0)
    t = 5.0
    while core.report(t).mode == AgentMode.OVERRUN and t < 10.0:  # 100 Hz again
        t += 0.01
        core.on_uplink(Command(station=STATION, seq=int(100 * t), phase="join",
                               mission_time=t, position=(0.0, 0.0, 10.0), yaw=0.0, stamp=t), t)
        core.on_odometry(ground, t)
        core.step(t)
    assert core.report(t).mode == AgentMode.TRACKING and t < 8.0
