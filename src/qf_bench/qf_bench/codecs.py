"""Micro-benchmark of the hot messages' codecs: rclpy's serialization against ``struct``.

``python -m qf_bench.codecs [--number N] [--repeat R]`` prints the time per
call [µs] of the old and the new way, for the two messages of every control period
(``nav_msgs/Odometry`` plant -> agent and ``qf_interfaces/ControlInput`` agent ->
plant, 100 Hz per quadcopter each):

* **message level**: ``serialize_message`` of a built message against the encoders of
  :mod:`qf_ros.cdr`, and ``deserialize_message`` against its decoders (the
  odometry's with and without its covariances: rclpy reads them anyway);
* **state level**, what a node does per message: the plant's
  ``serialize_message(odometry_from_state(...))`` against ``OdometryWriter.encode``
  and ``control_from_message(deserialize_message(...))`` against
  ``control_from_bytes``; the agent's ``state_from_odometry(deserialize_message(...))``
  against ``state_from_odometry_bytes`` and ``serialize_message(control_message(...))``
  against ``ControlWriter.encode``.

``Publisher.publish(msg)`` converts and serializes in C much as ``serialize_message``
does, so the old figures stand for what publishing a message object costs. Each
figure is the best of ``repeat`` runs of ``number`` calls: the machine is shared, so
the least disturbed run is the closest to the cost of the code. Speed is only
printed, never asserted.
"""

from __future__ import annotations

import argparse
import timeit
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message

from qf_agent import conversions as agent_cv
from qf_core.names import WORLD_FRAME, body_frame
from qf_core.stamps import time_of
from qf_interfaces.msg import ControlInput
from qf_plant_sim import conversions as plant_cv
from qf_ros.cdr import (
    ControlEncoder,
    OdometryEncoder,
    decode_control,
    decode_odometry,
    decode_odometry_motion,
)

from .procs import machine_line

AGENT = 5
STAMP_NS = 1_734_000_000_123_456_789
"""A wall-clock-like stamp [ns]."""
STATE = np.array([12.0, 1.5, -4.0, -0.5, 20.0, 0.2, 0.7, 0.05, -0.1, 0.02, 0.15, -0.03])
"""x_q in paper order, flying."""
CONTROL = np.array([2.5, -0.2, 0.1, 0.3])
"""Υ = [u − m g, τ_ψ, τ_θ, τ_φ]."""


@dataclass(frozen=True)
class Case:
    """One operation done the old way and the new way."""

    name: str
    old: Callable[[], object]
    new: Callable[[], object]


@dataclass(frozen=True)
class Timing:
    """Best-of-repeat cost of one call [µs]."""

    name: str
    old_us: float
    new_us: float


def cases() -> list[Case]:
    """The operations, on a flying state and a control addressed to quadcopter 5."""
    odometry = plant_cv.odometry_from_state(STATE, time_of(STAMP_NS), AGENT)
    odometry_bytes = serialize_message(odometry)
    control = agent_cv.control_message(CONTROL, time_of(STAMP_NS), AGENT)
    control_bytes = serialize_message(control)
    m = decode_odometry_motion(odometry_bytes)
    odometry_encoder = OdometryEncoder(WORLD_FRAME, body_frame(AGENT))
    control_encoder = ControlEncoder(body_frame(AGENT))
    odometry_writer = plant_cv.OdometryWriter(AGENT)
    control_writer = agent_cv.ControlWriter(AGENT)
    u = CONTROL.tolist()
    return [
        Case("Odometry encode", lambda: serialize_message(odometry),
             lambda: odometry_encoder.encode(STAMP_NS, m.position, m.orientation, m.linear,
                                             m.angular)),
        Case("Odometry decode", lambda: deserialize_message(odometry_bytes, Odometry),
             lambda: decode_odometry(odometry_bytes)),
        Case("Odometry decode, no covariances",
             lambda: deserialize_message(odometry_bytes, Odometry),
             lambda: decode_odometry_motion(odometry_bytes)),
        Case("ControlInput encode", lambda: serialize_message(control),
             lambda: control_encoder.encode(STAMP_NS, *u)),
        Case("ControlInput decode", lambda: deserialize_message(control_bytes, ControlInput),
             lambda: decode_control(control_bytes)),
        Case("plant: state -> odometry bytes",
             lambda: serialize_message(plant_cv.odometry_from_state(
                 STATE, time_of(STAMP_NS), AGENT)),
             lambda: odometry_writer.encode(STATE, STAMP_NS)),
        Case("agent: odometry bytes -> state",
             lambda: agent_cv.state_from_odometry(deserialize_message(odometry_bytes, Odometry)),
             lambda: agent_cv.state_from_odometry_bytes(odometry_bytes)),
        Case("agent: control -> control bytes",
             lambda: serialize_message(agent_cv.control_message(
                 CONTROL, time_of(STAMP_NS), AGENT)),
             lambda: control_writer.encode(CONTROL, STAMP_NS)),
        Case("plant: control bytes -> control",
             lambda: plant_cv.control_from_message(
                 deserialize_message(control_bytes, ControlInput)),
             lambda: plant_cv.control_from_bytes(control_bytes)),
    ]


def best_us(call: Callable[[], object], number: int, repeat: int) -> float:
    """Best of ``repeat`` runs of ``number`` calls, per call [µs]."""
    return 1e6 * min(timeit.repeat(call, number=number, repeat=repeat)) / number


def measure(number: int, repeat: int) -> list[Timing]:
    """Every case, old and new, interleaved per repetition so load hits both alike."""
    timings = []
    for case in cases():
        old, new = [], []
        for _ in range(repeat):
            old.append(best_us(case.old, number, 1))
            new.append(best_us(case.new, number, 1))
        timings.append(Timing(case.name, min(old), min(new)))
    return timings


def table(timings: list[Timing]) -> str:
    """The figures as a small text table."""
    lines = [f"{'operation':<34} {'rclpy [µs]':>10} {'struct [µs]':>11} {'speed-up':>9}",
             "-" * 67]
    lines += [f"{t.name:<34} {t.old_us:>10.2f} {t.new_us:>11.2f} {t.old_us / t.new_us:>8.1f}x"
              for t in timings]
    return "\n".join(lines)


def micro_main(argv: list[str] | None, module: str, description: str, number: int,
               report: Callable[[int, int], str]) -> int:
    """The command line of a micro-benchmark: ``--number``, ``--repeat``, then the
    machine line and ``report(number, repeat)``, the table."""
    parser = argparse.ArgumentParser(prog=f"python -m {module}", description=description)
    parser.add_argument("--number", type=int, default=number,
                        help=f"calls per run (default {number})")
    parser.add_argument("--repeat", type=int, default=7,
                        help="runs per operation; the best is printed (default 7)")
    args = parser.parse_args(argv)
    print(f"{machine_line()}; best of {args.repeat} runs of {args.number} calls")
    print(report(args.number, args.repeat))
    return 0


def main(argv: list[str] | None = None) -> int:
    return micro_main(argv, "qf_bench.codecs",
                      "µs per call of rclpy's (de)serialization and the struct codecs", 20000,
                      lambda number, repeat: table(measure(number, repeat)))


if __name__ == "__main__":
    raise SystemExit(main())
