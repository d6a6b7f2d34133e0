"""Reference closed-loop runs of the pure cores, for the hot-path equivalence test.

One quadcopter flies a short mission without ROS: the agent's core
(:class:`qf_agent.agent_core.AgentCore`: source selection, guidance, run-time guards,
the LQR PI law) and the plant's cores (:class:`qf_plant_sim.failsafe.PlantFailsafe`,
:class:`qf_plant_sim.disturbance.Disturbances`, :class:`qf_plant_sim.simulator.PlantSimulator`)
are called in the order the nodes call them, once per control period T = 10 ms::

    t_k = k T:   uplink command (every 50 ms, stamped t_k, unless the link is down)
                 Υ_k = core.step(t_k)                     (agent_node._control_step)
                 plant: failsafe.update(t_k, x), Υ or the failsafe's, sim.advance(Υ, T, w, c_d)
                 core.on_odometry(measured(x(t_k + T)), t_k + T)   (unless dropped)

The virtual leader (VL) is written out here, so the runs depend on no planner: it holds
its start (the join), moves at a constant velocity, sweeps sideways (a sinusoid: the
feed-forward sees an acceleration), climbs while moving (the height change) and hovers.
The start, offset and initial position are quadcopter 1's of
``missions/paper_scenario.yaml`` (formation 2's vehicle mass for model following).

Cases: both schemes (servo 2 kg, model following 3 kg), each with and without command
feed-forward; one with a large command step that saturates the actuators (anti-windup)
and late periods (dropped odometry, so one step integrates several periods); one with
wind, gusts and odometry noise whose control link is cut (the plant's failsafe holds,
then lands, then hands back) and whose uplink is lost (the agent holds, then lands).

The stored trajectories are those of the implementation at the commit that wrote
them; ``test_hot_path_equivalence.py`` re-runs the cases and compares.  Re-write
them only when a change of the closed loop is intended::

    python test/unit/hot_path_reference.py --write     # test/unit/data/hot_path_reference.npz
    python test/unit/hot_path_reference.py             # run and compare, no write

Units: positions [m; world ENU], Υ = [u − m g [N], τ_ψ, τ_θ, τ_φ [rad/s²]], times [s].
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import qf_model as dyn
from qf_agent.agent_core import AgentCore
from qf_agent.failover.source_selection import Command
from qf_agent.settings import AgentSettings
from qf_core.vocabulary import PlantControl
from qf_mission.disturbance import DisturbanceConfig
from qf_plant_sim.disturbance import Disturbances
from qf_plant_sim.failsafe import PlantFailsafe
from qf_plant_sim.simulator import PlantSimulator

DATA = Path(__file__).resolve().parent / "data" / "hot_path_reference.npz"
"""Where the reference trajectories are stored."""
PERIOD = 0.01
"""Control period T and plant tick [s] (100 Hz, the nodes' defaults)."""
COMMAND_EVERY = 5
"""Uplink commands every 5 periods (20 Hz, the ground station's rate)."""
STATION = "formation1/ground_station"
START = (0.0, 60.0, 10.0)
"""VL start [m] (formation 1 of the paper scenario)."""
OFFSET = (-10.0, 0.0, 0.0)
"""Formation offset of quadcopter 1 [m]."""
INITIAL_POSITION = (-14.0, 63.0, 0.0)
"""Initial position of quadcopter 1, on the ground [m]."""
PLANT_MODES = {mode: i for i, mode in enumerate(PlantControl)}
"""Failsafe modes as stored (index in :class:`PlantControl`)."""

Vector = tuple[float, float, float]


# -- the virtual leader ----------------------------------------------------------------

@dataclass(frozen=True)
class Leg:
    """One leg of the VL: ``duration`` [s] at ``velocity`` [m/s], plus an optional sweep
    ``amplitude · sin(2π τ / period)`` [m] along ``sweep_axis`` (τ: time in the leg)."""

    duration: float
    velocity: Vector = (0.0, 0.0, 0.0)
    amplitude: float = 0.0
    period: float = 15.0
    sweep_axis: int = 1


#: join (hold the start), move, sweep while moving, climb while moving (height change), hover.
LEGS: tuple[Leg, ...] = (
    Leg(8.0),
    Leg(5.0, (2.5, 0.0, 0.0)),
    Leg(5.0, (2.0, 0.0, 0.0), amplitude=3.0, period=10.0),
    Leg(4.0, (1.5, 0.0, 1.5)),
    Leg(1e9),
)


def leader(t: float, legs: tuple[Leg, ...] = LEGS,
           start: Vector = START) -> tuple[Vector, Vector, Vector]:
    """VL position [m], velocity [m/s] and acceleration [m/s²] at mission time ``t`` [s]."""
    p = list(start)
    for leg in legs:
        tau = min(t, leg.duration)
        w = 2.0 * math.pi / leg.period
        v = list(leg.velocity)
        a = [0.0, 0.0, 0.0]
        for i in range(3):
            p[i] += leg.velocity[i] * tau
        if leg.amplitude:
            i = leg.sweep_axis
            p[i] += leg.amplitude * math.sin(w * tau)
            v[i] += leg.amplitude * w * math.cos(w * tau)
            a[i] = -leg.amplitude * w * w * math.sin(w * tau)
        if t <= leg.duration:
            return (p[0], p[1], p[2]), (v[0], v[1], v[2]), (a[0], a[1], a[2])
        t -= leg.duration
    raise AssertionError("the last leg never ends")


def jump(t: float) -> tuple[Vector, Vector, Vector]:
    """A VL that jumps 60 m along x and 25 m up at t = 2 s: the actuators saturate."""
    at_rest: Vector = (0.0, 0.0, 0.0)
    if t < 2.0:
        return START, at_rest, at_rest
    return (START[0] + 60.0, START[1], START[2] + 25.0), at_rest, at_rest


# -- the cases ---------------------------------------------------------------------------

Interval = tuple[float, float]


@dataclass(frozen=True)
class Case:
    """One closed-loop run (module docstring).

    :param agent: :class:`AgentSettings` fields that differ from the defaults.
    :param steps: control periods flown.
    :param leader: the VL, t -> (position, velocity, acceleration).
    :param initial_position: the plant's initial position [m] (at rest).
    :param uplink_down: times [s] when no command reaches the agent.
    :param control_down: times [s] when the agent's control does not reach the plant.
    :param drop_odometry: steps after which the plant's odometry is lost (a late period).
    :param neighbour: (position [m], heard until [s]) of a neighbour whose status the
        agent hears every 100 ms (the separation guard), or None.
    :param plant: :class:`PlantFailsafe` (control_timeout, hold_time, descent_rate).
    :param disturbance: the plant's wind, gusts and noise.
    """

    agent: dict[str, object]
    steps: int = 2400
    leader: Callable[[float], tuple[Vector, Vector, Vector]] = leader
    initial_position: Vector = INITIAL_POSITION
    uplink_down: tuple[Interval, ...] = ()
    control_down: tuple[Interval, ...] = ()
    drop_odometry: Callable[[int], bool] = lambda k: False
    neighbour: tuple[Vector, float] | None = None
    plant: tuple[float, float, float] = (0.5, 10.0, 0.5)
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig)


SERVO = {"scheme": "servo", "mass": 2.0}
MODEL_FOLLOWING = {"scheme": "model_following", "mass": 3.0}

CASES: dict[str, Case] = {
    # the paper's law; a neighbour on the path engages the separation guard (min 5 m)
    "servo": Case({**SERVO, "feedforward": False, "min_separation": 5.0},
                  neighbour=((2.0, 60.0, 10.5), 15.0)),
    "servo_feedforward": Case({**SERVO, "feedforward": True}),
    "model_following": Case({**MODEL_FOLLOWING, "feedforward": False}),
    # a geofence ceiling at 13 m clamps the climb of the height change
    "model_following_feedforward": Case(
        {**MODEL_FOLLOWING, "feedforward": True, "geofence_shape": "box",
         "geofence_bounds": (-100.0, 200.0, -100.0, 200.0), "geofence_ceiling": 13.0}),
    # a 60 m / 25 m command step from hover: Υ saturates, the integrator is held (anti-windup);
    # every 37th odometry is lost, so the next period integrates two periods
    "saturation": Case({**SERVO, "feedforward": False, "actuator_guard": True},
                       steps=1200, leader=jump, initial_position=(-10.0, 60.0, 10.0),
                       drop_odometry=lambda k: k % 37 == 36),
    # wind, gusts and noise; the control link is cut 10-14 s (failsafe hold 0.5 s after,
    # landing 2 s later, handed back at 14 s); the uplink is lost from 17 s (hold, land)
    "failsafe": Case({**MODEL_FOLLOWING, "feedforward": True, "land_timeout": 3.0,
                      "landing_rate": 2.0},
                     steps=2600, control_down=((10.0, 14.0),), uplink_down=((17.0, 1e9),),
                     plant=(0.5, 2.0, 0.5),
                     disturbance=DisturbanceConfig(wind=(2.0, -1.0, 0.0), gust_intensity=7.7,
                                                   drag_coefficient=0.5, noise_position=0.01,
                                                   noise_velocity=0.02, seed=7)),
}


def _within(t: float, intervals: tuple[Interval, ...]) -> bool:
    return any(start <= t < end for start, end in intervals)


def run(case: Case) -> dict[str, np.ndarray]:
    """Fly ``case`` (module docstring) and return its trajectories.

    :return: ``position`` (steps, 3) [m] of the plant after each period; ``control``
        (steps, 4) the agent's Υ of each period (NaN: none sent); ``applied`` (steps, 4)
        the Υ the plant integrated (the agent's or its failsafe's), only when the
        failsafe took over at some time (else it is ``control``, held); ``plant_mode``
        (steps,) the failsafe mode (index in :class:`PlantControl`); ``counts``: periods
        with saturated Υ, separation hold, geofence clamp and refused steps.
    """
    settings = dataclasses.replace(AgentSettings(), formation_offset=OFFSET,
                                   **case.agent)  # type: ignore[arg-type]
    core = AgentCore(settings, None)
    law = core.controller.controller
    params = dyn.QuadcopterParameters(mass=settings.mass)
    sim = PlantSimulator(params, dyn.hover_state(case.initial_position))
    failsafe = PlantFailsafe(settings.agent, params, *case.plant)
    disturbances = Disturbances(case.disturbance, PERIOD, settings.agent)
    held = np.zeros(dyn.N_CONTROLS)  # the plant's latest valid control
    position = np.zeros((case.steps, 3))
    control = np.full((case.steps, dyn.N_CONTROLS), math.nan)
    applied = np.zeros((case.steps, dyn.N_CONTROLS))
    plant_mode = np.zeros(case.steps, dtype=np.int8)
    saturated = holding = clamped = refused = 0
    core.on_odometry(disturbances.measured(sim.state), 0.0)
    for k in range(case.steps):
        now = k * PERIOD
        if k % COMMAND_EVERY == 0 and not _within(now, case.uplink_down):
            p, v, a = case.leader(now)
            core.on_uplink(Command(station=STATION, seq=k // COMMAND_EVERY, phase="track",
                                   mission_time=now, position=p, yaw=0.0, stamp=now,
                                   session=1, velocity=v, acceleration=a), now)
        if case.neighbour is not None and k % 10 == 0 and now < case.neighbour[1]:
            core.neighbours.heard(2, case.neighbour[0], now)
        period = core.step(now)
        if period is not None and period.refused is not None:
            refused += 1
        if period is not None and period.control is not None:
            control[k] = period.control
            saturated += bool(law.saturated.any())
            if not _within(now, case.control_down):
                held = np.array(period.control, dtype=float)
                failsafe.on_control(now)
        report = core.report(now)
        holding += report.separation_hold
        clamped += report.geofence_clamped
        failsafe.update(now, sim.state)
        agent_in_command = failsafe.mode == PlantControl.AGENT
        u = held if agent_in_command else failsafe.control(sim.state)
        state = sim.advance(u, PERIOD, disturbances.wind(), disturbances.drag_coefficient)
        position[k] = state[list(dyn.POSITION_INDICES)]
        applied[k] = u
        plant_mode[k] = PLANT_MODES[PlantControl(failsafe.mode)]
        if not case.drop_odometry(k):
            core.on_odometry(disturbances.measured(sim.state), now + PERIOD)
    out = {"position": position, "control": control, "plant_mode": plant_mode,
           "counts": np.array([saturated, holding, clamped, refused], dtype=np.int64)}
    if np.any(plant_mode != PLANT_MODES[PlantControl.AGENT]):
        out["applied"] = applied
    return out


COUNTS = ("saturated", "separation hold", "geofence clamp", "refused")
"""What ``counts`` of :func:`run` counts, in order."""


def run_all() -> dict[str, np.ndarray]:
    """Every case, flattened to ``<case>/<array>`` for :func:`numpy.savez_compressed`."""
    return {f"{name}/{key}": value for name, case in CASES.items()
            for key, value in run(case).items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--write", action="store_true",
                        help=f"write the trajectories to {DATA} (else compare with it)")
    args = parser.parse_args(argv)
    runs = run_all()
    for name in CASES:
        counts = dict(zip(COUNTS, runs[f"{name}/counts"].tolist()))
        modes = sorted({list(PLANT_MODES)[m] for m in runs[f"{name}/plant_mode"].tolist()})
        final = runs[f"{name}/position"][-1].round(2).tolist()
        print(f"{name}: {counts}; plant modes {modes}; final position {final} m")
    if args.write:
        DATA.parent.mkdir(exist_ok=True)
        np.savez_compressed(DATA, **runs)
        print(f"wrote {DATA} ({DATA.stat().st_size / 1e3:.0f} kB)")
        return 0
    stored = np.load(DATA)
    worst = max(float(np.nanmax(np.abs(stored[key] - value)))
                for key, value in runs.items() if not key.endswith(("counts", "plant_mode")))
    print(f"largest difference from {DATA.name}: {worst:.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
