#!/usr/bin/env python3
"""First flight: both formations take off, each flies to a point, both land.

    python tools/run_mission.py --mission missions/interactive.yaml \
        --script examples/first_flight.py

or, against a run already flying ``missions/interactive.yaml`` (its ROS_DOMAIN_ID)::

    ROS_DOMAIN_ID=<the run's> python examples/first_flight.py

Formation 1 (the triangle, quads 1-3, on the ground around (0, 60, 0)) flies at 14 m,
formation 2 (the parallelogram, quads 4-7, around (0, 0, 0)) at 5 m: 9 m apart in
height, more than the 8 m the stations keep between formations whose footprints
overlap, and here they do not overlap either (60 m apart in y). Each climbs in 12 s.
Exit code 0 when every goal was flown to its end; else 1, with the goal and the
station's reason on stderr.
"""

from __future__ import annotations

import sys

from qf_client import Fleet, Outcome, run_script, wait_all

HIGH = 14.0  # [m] formation 1's height
LOW = 5.0  # [m] formation 2's height
CLIMB = 12.0  # [s] of each take-off
SPEED = 3.0  # [m/s] along each leg
TIMEOUT = 180.0  # [s; the run's clock] for each step (a take-off joins in about 15 s)
POINTS = {1: (30.0, 60.0, HIGH), 2: (30.0, 0.0, LOW)}  # [m; world] where each flies


def say(step: str, outcomes: list[Outcome]) -> None:
    print(f"{step}: " + "; ".join(f"formation {f} {o.message}" for f, o in
                                  zip(POINTS, outcomes)), flush=True)


def first_flight(fleet: Fleet) -> None:
    f1, f2 = fleet.formation(1), fleet.formation(2)
    say("took off", wait_all([f1.takeoff(HIGH, CLIMB), f2.takeoff(LOW, CLIMB)], TIMEOUT))
    say("arrived", wait_all([f1.go_to(POINTS[1], speed=SPEED),
                             f2.go_to(POINTS[2], speed=SPEED)], TIMEOUT))
    fleet.sleep(3.0)  # a hover there, on the run's clock
    say("landed", wait_all([f1.land(), f2.land()], TIMEOUT))


if __name__ == "__main__":
    sys.exit(run_script(first_flight))
