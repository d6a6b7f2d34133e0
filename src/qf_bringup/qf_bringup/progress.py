"""The progress line a run prints every few seconds: the clocks, each station and quadcopter.

``t=  12.3 s sim=12.40 s x1.9 GS1:track/1 GS2:sweep/2 q1:GS/0.2m q2:R1/0.4m q3:LOST``:
mission time; in lockstep, sim time, the real-time factor and the participants
declared dead; each station's phase and the formations it covers (``lost:`` the
quadcopters it lost); each quadcopter's command source (``GS``, ``R<n>`` a relay of
quad n, ``--`` none) and formation error [m], or ``DEAD`` (its process exited),
``?`` (never heard), ``LOST`` (its status older than :data:`LOST_AFTER`),
``NO-ODOM``, ``OVERRUN@<rate>Hz``.
"""

from __future__ import annotations

import time
from typing import Any

from qf_core.node_kinds import NodeKind
from qf_core.stamps import seconds
from qf_core.vocabulary import AgentMode
from qf_lockstep.clock import LockstepClock

from .monitor import MissionMonitor, fmt
from .run import Run

LOST_AFTER = 1.0  # [s] an agent status older than this shows the agent LOST


def progress_line(run: Run, monitor: MissionMonitor, clock: float | None,
                  lockstep: LockstepClock | None = None) -> str:
    """The line (module docstring).

    :param clock: mission time [s], None before it started.
    :param lockstep: the run's clock in lockstep; None on the wall clock, where a
        status is aged by when it arrived, not by its stamp.
    """
    parts = [f"t={fmt(clock, '6.1f')} s"]
    if lockstep is not None:
        dead = sorted(lockstep.barrier.dead)
        parts.append(f"sim={lockstep.now:.2f} s x{lockstep.real_time_factor:.1f}"
                     + (f" dead:{','.join(dead)}" if dead else ""))
    for formation in run.mission.formation_ids:
        seen = monitor.stations.get(formation)
        if run.quad_process_dead(NodeKind.GROUND_STATION, formation, 0):
            parts.append(f"GS{formation}:DEAD")
        elif seen is not None:
            msg: Any = seen.message
            covering = ",".join(map(str, msg.covering)) or "-"
            lost = ",".join(f"q{a}" for a in msg.agents_lost)
            parts.append(f"GS{formation}:{msg.phase}/{covering}"
                         + (f" lost:{lost}" if lost else ""))
    now = lockstep.now if lockstep is not None else time.monotonic()
    for formation, agent in run.quads:
        seen = monitor.agents.get(agent)
        if run.quad_process_dead(NodeKind.AGENT, formation, agent):
            parts.append(f"q{agent}:DEAD")
            continue
        if seen is None:
            parts.append(f"q{agent}:?")
            continue
        status: Any = seen.message
        heard = seen.at if lockstep is None else seconds(status.header.stamp)
        if now - heard > LOST_AFTER:
            parts.append(f"q{agent}:LOST")
            continue
        if status.odometry_lost:
            parts.append(f"q{agent}:NO-ODOM")
            continue
        if status.mode == AgentMode.OVERRUN:  # below its stable rate: holding or landing
            parts.append(f"q{agent}:OVERRUN@{status.control_rate:.0f}Hz")
            continue
        e = status.formation_error
        err = (e.x**2 + e.y**2 + e.z**2) ** 0.5
        source = str(status.command_source)
        src = {"ground_station": "GS", "none": "--"}.get(source,
                                                         source.replace("relay:quad", "R"))
        parts.append(f"q{agent}:{src}/{err:.1f}m")
    return " ".join(parts)
