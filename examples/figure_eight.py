#!/usr/bin/env python3
"""Both formations fly a figure eight, formation 1 at 30 m above formation 2 at 12 m.

    python tools/run_mission.py --mission missions/interactive.yaml \
        --script examples/figure_eight.py

The two figure eights share their centre, so the footprints overlap all the way round:
the stations keep formations whose footprints overlap at least 8 m apart in height, and
18 m is. Both fly home again before they land, never one down onto the other.
"""

from __future__ import annotations

import math
import sys

from qf_client import Fleet, Point3, run_script, wait_all

HIGH, LOW = 30.0, 12.0  # [m] heights of formations 1 and 2
CENTRE = (0.0, 30.0)  # [m; world x, y] of both figure eights
HALF_WIDTH, HALF_HEIGHT = 50.0, 25.0  # [m] of the figure eight along x and y
POINTS = 16  # waypoints around it
HOMES = {1: (0.0, 60.0), 2: (0.0, 0.0)}  # [m; world x, y] where each took off
SPEED = 3.0  # [m/s]
TIMEOUT = 300.0  # [s; the run's clock] for each step (the figure eight takes about 2 min)


def figure_eight(z: float) -> list[Point3]:
    """The figure eight at height ``z`` [m]: x = x0 + a sin s, y = y0 + b sin 2s for s in
    (0, 2 pi], :data:`POINTS` waypoints [m; world], the last one back at the centre."""
    return [(CENTRE[0] + HALF_WIDTH * math.sin(s), CENTRE[1] + HALF_HEIGHT * math.sin(2 * s),
             z) for s in (2 * math.pi * k / POINTS for k in range(1, POINTS + 1))]


def fly(fleet: Fleet) -> None:
    f1, f2 = fleet.formation(1), fleet.formation(2)
    wait_all([f1.takeoff(HIGH), f2.takeoff(LOW)], TIMEOUT)
    wait_all([f1.go_to((*CENTRE, HIGH), speed=SPEED),
              f2.go_to((*CENTRE, LOW), speed=SPEED)], TIMEOUT)
    print("at the centre, flying the figure eights", flush=True)
    paths = [f1.follow_path(figure_eight(HIGH), speed=SPEED),
             f2.follow_path(figure_eight(LOW), speed=SPEED)]
    while not all(p.done for p in paths):  # the progress, every 10 s of the run's clock
        fleet.sleep(10.0)
        left = [f"{p.feedback.distance_left:.0f} m" if p.feedback else "-" for p in paths]
        print(f"left to fly: formation 1 {left[0]}, formation 2 {left[1]}", flush=True)
    wait_all(paths, TIMEOUT)
    wait_all([f1.go_to((*HOMES[1], HIGH), speed=SPEED),
              f2.go_to((*HOMES[2], LOW), speed=SPEED)], TIMEOUT)
    wait_all([f1.land(), f2.land()], TIMEOUT)
    print("landed", flush=True)


if __name__ == "__main__":
    sys.exit(run_script(fly))
