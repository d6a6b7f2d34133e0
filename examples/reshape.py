#!/usr/bin/env python3
"""Formation 2 takes off, flies into a line 10 m apart, holds it a while, and lands.

    python tools/run_mission.py --mission missions/interactive.yaml \
        --script examples/reshape.py

The station checks the transition before it accepts it (no two slots closer than the
mission's ``min_separation`` at any time of it, the height separation to formation 1
kept); ``wait()`` raises its refusal with the reason, or returns once the transition's
duration has passed on the run's clock.
"""

from __future__ import annotations

import sys

from qf_client import Fleet, run_script

HEIGHT = 12.0  # [m]
SPACING = 10.0  # [m] between neighbours in the line
DURATION = 10.0  # [s] of the transition
TIMEOUT = 180.0  # [s; the run's clock] for each step


def fly(fleet: Fleet) -> None:
    f2 = fleet.formation(2)
    print(f2.takeoff(HEIGHT).wait(TIMEOUT).message, flush=True)
    print(f2.reshape("line", spacing=SPACING, duration=DURATION).wait(TIMEOUT).message,
          flush=True)
    fleet.sleep(5.0)
    print(f2.land().wait(TIMEOUT).message, flush=True)


if __name__ == "__main__":
    sys.exit(run_script(fly))
