#!/usr/bin/env python3
"""Fly a qf mission: its nodes in processes of their own, recorded to an MCAP bag.

    python tools/run_mission.py --mission missions/paper_scenario.yaml [--duration S] \
        [--bag-dir DIR]
        [--clock auto|wall|lockstep] [--max-speed X] [--layout L] [--script FILE]

The mission file is validated before anything starts (exit code 2 on a bad
file, with the field named). The script starts the recorder, the ground
stations, and a plant and an agent per quadcopter, waits until the graph is
up, shows progress, applies the mission's scripted faults, and at the end (or
on Ctrl-C) stops every node cleanly, recorder last, so the bag is complete.
It prints a summary computed from the bag and exits 0 when every quadcopter
finished within --tolerance of its slot, 1 otherwise, 130 on Ctrl-C.

``--clock auto`` (the default) first measures this machine for about a second
(the per-quadcopter maths and the cost of a message, against its free cores) and
flies the wall clock where it holds the mission's control rates, lockstep where it
does not, and says which and why (``summary.json``: ``clock``, ``clock_reason``).
``--clock wall`` forces real time, with a warning when the measurement says the
rates will not hold; the agents then go into overrun below the rate their design is
stable at (hold, then land).

``--script FILE`` runs ``python FILE`` once the graph is up (the run's
ROS_DOMAIN_ID, and QF_CLOCK=wall|lockstep for ``qf_client``), its output on this
terminal; the run ends when it exits and exits with its code (the summary still
written). A Ctrl-C or ``--duration`` stops the script first (the latter: exit 1).

``--clock lockstep`` runs the whole graph on sim time stepped by this script
(``/clock``, :mod:`qf_lockstep.node_side`): trajectories no longer depend on the
machine's load or the process layout, and the run goes as fast as the CPU
allows, or at most ``--max-speed`` times real time.
"""

from __future__ import annotations

import sys
from pathlib import Path

# A Ctrl-C while the modules below import (seconds on a loaded machine) ends the
# script quietly with 130; once the run starts, StopRequest takes the signals.
from qf_ros.bootstrap import exit_quietly_on_stop_signals

exit_quietly_on_stop_signals()

from qf_bringup.run import Run  # noqa: E402
from qf_bringup.session import Prepared, fly, prepare, run_parser  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PROG = "run_mission"


def main(argv: list[str] | None = None) -> int:
    args = run_parser(__doc__.split("\n\n")[0], ROOT).parse_args(argv)
    prepared = prepare(args, PROG)
    if not isinstance(prepared, Prepared):
        return prepared
    run = Run(prepared.mission, args.mission, prepared.bag, prepared.domain, args.layout,
              args.executor, args.clock, args.respawn_limit)
    return fly(args, run, prepared.domain, PROG, clock_choice=prepared.clock)


if __name__ == "__main__":
    sys.exit(main())
