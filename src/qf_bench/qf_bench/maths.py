"""Micro-benchmark of the maths of one quadcopter-step: the plant step and the control law.

``python -m qf_bench.maths [--steps N] [--repeat R]`` flies one quadcopter in a
closed loop of the pure cores, without ROS, as the nodes call them once per period
T = 10 ms, and prints the time per quadcopter-step [µs] of

* **plant**: :meth:`PlantFailsafe.update`, the failsafe's control when it is in command,
  :meth:`Disturbances.wind`, :meth:`PlantSimulator.advance` over T (5 RK4 steps of eq. 2)
  and :meth:`Disturbances.measured` (what ``plant_node._advance`` and ``_tick`` run);
* **control**: :meth:`AgentCore.on_odometry` and :meth:`AgentCore.step` (source selection,
  guidance, the run-time guards and the LQR PI law; what ``agent_node._control_step``
  runs), with a command every 5 periods (:meth:`AgentCore.on_uplink`, not timed);

for both schemes (servo 2 kg, model following 3 kg), with and without command
feed-forward. The virtual leader holds for the first 40 % of the run (the join from
the ground) and then moves at 2.5 m/s.

Times are the CPU time of the benchmark's thread (``time.thread_time``), so the time
the scheduler gives other processes on a shared machine is not counted; the cost of
reading that clock (measured, :func:`clock_cost`) is taken off. Each figure is the best
of ``repeat`` runs of the mean over the run: the least disturbed run is the closest to
the cost of the maths. Speed is only printed, never asserted.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from dataclasses import dataclass

import numpy as np

import qf_model as dyn
from qf_agent.agent_core import AgentCore
from qf_agent.failover.source_selection import Command
from qf_agent.settings import AgentSettings
from qf_core.vocabulary import PlantControl, Scheme
from qf_mission.disturbance import DisturbanceConfig
from qf_plant_sim.disturbance import Disturbances
from qf_plant_sim.failsafe import PlantFailsafe
from qf_plant_sim.simulator import PlantSimulator

from .procs import machine_line

PERIOD = 0.01
"""Control period and plant tick [s]."""
COMMAND_EVERY = 5
"""Periods between two uplink commands (20 Hz)."""
SPEED = 2.5
"""Speed of the virtual leader once it moves [m/s, along x]."""
START = (0.0, 0.0, 10.0)
"""Virtual-leader start [m; world]."""


@dataclass(frozen=True)
class Timing:
    """Mean cost of one quadcopter-step [µs] in the best of the repeated runs."""

    scheme: str
    feedforward: bool
    plant_us: float
    control_us: float


def clock_cost(samples: int = 20000) -> float:
    """What one timed interval adds by reading the clock [s]: the least of ``samples``
    empty intervals."""
    clock = time.thread_time
    return min(-clock() + clock() for _ in range(samples))


def fly(scheme: str, feedforward: bool, steps: int) -> tuple[float, float]:
    """One closed-loop run; (plant, control) CPU seconds spent over ``steps`` periods,
    clock reads included (:func:`measure` takes them off)."""
    mass = 2.0 if scheme == Scheme.SERVO else 3.0
    settings = dataclasses.replace(AgentSettings(), scheme=scheme, mass=mass,
                                   feedforward=feedforward)
    core = AgentCore(settings, None)
    params = dyn.QuadcopterParameters(mass=mass)
    sim = PlantSimulator(params, dyn.hover_state((3.0, -2.0, 0.0)))
    failsafe = PlantFailsafe(settings.agent, params, 0.5, 10.0, 0.5)
    disturbances = Disturbances(DisturbanceConfig(), PERIOD, settings.agent)
    held = np.zeros(dyn.N_CONTROLS)
    clock = time.thread_time
    plant = control = 0.0
    hold_until = 0.4 * steps * PERIOD
    core.on_odometry(disturbances.measured(sim.state), 0.0)
    for k in range(steps):
        now = k * PERIOD
        if k % COMMAND_EVERY == 0:
            moving = now > hold_until
            x = START[0] + (SPEED * (now - hold_until) if moving else 0.0)
            core.on_uplink(Command(station="formation1/ground_station", seq=k, phase="track",
                                   mission_time=now, position=(x, START[1], START[2]),
                                   yaw=0.0, stamp=now, session=1,
                                   velocity=(SPEED if moving else 0.0, 0.0, 0.0)), now)
        start = clock()
        period = core.step(now)
        control += clock() - start
        if period is not None and period.control is not None:
            held = period.control
            failsafe.on_control(now)
        start = clock()
        failsafe.update(now, sim.state)
        u = held if failsafe.mode == PlantControl.AGENT else failsafe.control(sim.state)
        sim.advance(u, PERIOD, disturbances.wind(), disturbances.drag_coefficient)
        measured = disturbances.measured(sim.state)
        middle = clock()
        core.on_odometry(measured, now + PERIOD)
        end = clock()
        plant += middle - start
        control += end - middle
    return plant, control


def measure(steps: int, repeat: int) -> list[Timing]:
    """Best-of-``repeat`` mean per step for every scheme, with and without feed-forward.

    Per step the plant is one timed interval and the control two (step, odometry).
    """
    overhead = clock_cost()
    timings = []
    for scheme in (Scheme.SERVO, Scheme.MODEL_FOLLOWING):
        for feedforward in (False, True):
            runs = [fly(scheme, feedforward, steps) for _ in range(repeat)]
            timings.append(Timing(str(scheme), feedforward,
                                  1e6 * (min(p for p, _ in runs) / steps - overhead),
                                  1e6 * (min(c for _, c in runs) / steps - 2 * overhead)))
    return timings


def table(timings: list[Timing]) -> str:
    """The figures as a small text table."""
    lines = [f"{'scheme':<16} {'feed-forward':<13} {'plant [µs]':>11} {'control [µs]':>13}",
             "-" * 56]
    lines += [f"{t.scheme:<16} {'yes' if t.feedforward else 'no':<13} {t.plant_us:>11.1f} "
              f"{t.control_us:>13.1f}" for t in timings]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m qf_bench.maths",
        description="µs per quadcopter-step of the plant maths and the control maths")
    parser.add_argument("--steps", type=int, default=2000,
                        help="control periods per run (default 2000: 20 s)")
    parser.add_argument("--repeat", type=int, default=5,
                        help="runs per case; the best is printed (default 5)")
    args = parser.parse_args(argv)
    print(f"{machine_line()}; best of {args.repeat} runs of {args.steps} steps")
    print(table(measure(args.steps, args.repeat)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
