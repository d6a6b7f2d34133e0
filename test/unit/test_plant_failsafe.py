"""The plant's failsafe: hold the height and brake, land after the hold time, hand back."""

from __future__ import annotations

import numpy as np
import pytest

from qf_mission.geofence import fence_from_parameters
from qf_model import PHI, THETA, X_DOT, Y_DOT, Z_DOT, QuadcopterParameters, X, Y, Z, hover_state
from qf_plant_sim.failsafe import PlantFailsafe
from qf_plant_sim.simulator import PlantSimulator, failsafe_control

DT = 0.01  # [s] one plant tick


def flying(params: QuadcopterParameters) -> np.ndarray:
    """At 12 m, 3 m/s east and 2 m/s north, climbing 0.5 m/s, pitched and rolled."""
    state = hover_state((5.0, -3.0, 12.0), 0.2)
    state[[X_DOT, Y_DOT, Z_DOT, THETA, PHI]] = (3.0, 2.0, 0.5, -0.1, 0.1)
    return state


def fly(failsafe: PlantFailsafe, sim: PlantSimulator, start: float, seconds: float,
        agent_control: np.ndarray | None = None) -> list[tuple[float, np.ndarray, str]]:
    """Ticks of the plant node: the agent's control while it is sent, else the failsafe's."""
    trace = []
    now = start
    for _ in range(round(seconds / DT)):
        if agent_control is not None:
            failsafe.on_control(now)
        failsafe.update(now, sim.state)
        control = (agent_control if failsafe.mode == "agent" and agent_control is not None
                   else failsafe.control(sim.state))
        state = sim.advance(control, DT)
        now += DT
        trace.append((now, state, failsafe.mode))
    return trace


def test_a_plant_whose_agent_died_holds_its_height_brakes_and_lands_after_the_hold() -> None:
    params = QuadcopterParameters(mass=2.0)
    sim = PlantSimulator(params, flying(params))
    failsafe = PlantFailsafe(2, params, control_timeout=0.5, hold_time=10.0, descent_rate=0.5)
    hover = np.zeros(4)
    fly(failsafe, sim, 0.0, 0.1, hover)  # the agent in command, then it dies at 0.1 s
    start = sim.state
    trace = fly(failsafe, sim, 0.1, 0.4, None)
    assert trace[-1][2] == "agent"  # within the control timeout: the held control
    switch = failsafe.update(0.61, sim.state)
    assert switch is not None and switch.to == "hold"
    assert "hold" in switch.line and "land after 10 s" in switch.line
    held_at = sim.state[Z]
    trace = fly(failsafe, sim, 0.61, 10.5, None)
    hold = [(t, s) for t, s, mode in trace if mode == "hold"]
    heights = np.array([s[Z] for _, s in hold])
    drift = np.array([np.hypot(s[X] - start[X], s[Y] - start[Y]) for _, s in hold])
    speed_after_5s = max(np.hypot(s[X_DOT], s[Y_DOT]) for t, s in hold if t > 5.6)
    print(f"hold: height {heights.min():.2f}..{heights.max():.2f} m (held {held_at:.2f}), "
          f"drift {drift.max():.2f} m, speed after 5 s {speed_after_5s:.3f} m/s")
    assert np.all(np.abs(heights - held_at) < 0.5)  # holds its height within 0.5 m
    assert drift.max() < 5.0  # brakes: 3.6 m/s stops within 5 m
    assert speed_after_5s < 0.05
    assert trace[-1][2] == "land" and hold[-1][0] == pytest.approx(10.61, abs=0.02)
    fly(failsafe, sim, 11.1, 30.0, None)
    assert sim.on_ground and failsafe.mode == "land"
    assert failsafe.control(sim.state)[0] == -params.hover_thrust  # motors off


def test_valid_control_hands_the_plant_back_and_a_new_loss_holds_the_new_height() -> None:
    params = QuadcopterParameters(mass=3.0)
    sim = PlantSimulator(params, hover_state((0.0, 0.0, 8.0)))
    failsafe = PlantFailsafe(5, params, control_timeout=0.5, hold_time=10.0, descent_rate=0.5)
    assert failsafe.update(0.0, sim.state) is None and failsafe.mode == "hold"
    failsafe.on_control(1.0)
    switch = failsafe.update(1.0, sim.state)
    assert switch is not None and switch.to == "agent" and "agent in command" in switch.line
    assert failsafe.update(1.5, sim.state) is None  # 0.5 s: not yet stale
    assert failsafe.update(1.51, sim.state) is not None and failsafe.mode == "hold"


def test_a_plant_out_of_the_geofence_lands_at_once_and_for_good() -> None:
    params = QuadcopterParameters(mass=2.0)
    failsafe = PlantFailsafe(1, params, control_timeout=0.5, hold_time=10.0, descent_rate=0.5)
    state = hover_state((0.0, 0.0, 8.0))
    failsafe.on_control(0.0)
    failsafe.update(0.0, state)
    failsafe.breach()
    switch = failsafe.update(0.01, state)
    assert switch is not None and switch.to == "land" and "geofence" in switch.line
    failsafe.on_control(0.02)
    assert failsafe.update(0.02, state) is None and failsafe.mode == "land"


def test_leaving_the_geofence_breaches_it_once_with_the_line_to_log() -> None:
    params = QuadcopterParameters(mass=2.0)
    failsafe = PlantFailsafe(3, params, control_timeout=0.5, hold_time=10.0, descent_rate=0.5)
    fence = fence_from_parameters("box", (-10.0, 10.0, -10.0, 10.0), 50.0, params.ground_height)
    assert failsafe.check_fence(None, hover_state((99.0, 0.0, 8.0))) is None  # no fence
    assert failsafe.check_fence(fence, hover_state((9.0, -9.0, 8.0))) is None
    assert not failsafe.fence_breached
    line = failsafe.check_fence(fence, hover_state((10.504, -2.0, 8.0)))
    assert line is not None and failsafe.fence_breached
    assert line.startswith("quad3: left the geofence (") and "[10.5, -2.0, 8.0] m" in line
    assert failsafe.check_fence(fence, hover_state((20.0, 0.0, 8.0))) is None  # said once


def test_a_plant_started_in_the_air_holds_there_from_its_first_tick() -> None:
    params = QuadcopterParameters(mass=2.0)
    failsafe = PlantFailsafe(1, params, control_timeout=0.5, hold_time=10.0, descent_rate=0.5)
    state = hover_state((0.0, 0.0, 8.0))
    failsafe.update(40.0, state)  # a respawned plant on a clock at 40 s
    assert failsafe.mode == "hold"
    assert failsafe.control(state)[0] == pytest.approx(0.0, abs=1e-9)  # hover thrust
    assert failsafe.update(49.9, state) is None
    assert failsafe.update(50.0, state) is not None and failsafe.mode == "land"


def test_failsafe_brake_tilts_against_the_horizontal_velocity() -> None:
    params = QuadcopterParameters(mass=2.0)
    state = hover_state((0.0, 0.0, 8.0))
    state[[X_DOT, Y_DOT]] = (2.0, 2.0)
    control = failsafe_control(state, params, hold_altitude=8.0)
    # x: ẍ = −u sin θ / m, so braking +ẋ wants θ > 0; y: ÿ ∝ sin φ wants φ < 0
    assert control[2] > 0 and control[3] < 0
