"""The words both sides of lockstep sim time share: the step, its topics, its phases (pure).

The node side (:mod:`qf_lockstep.node_side`) announces and acknowledges, the clock
side (:mod:`qf_lockstep.clock_side`) waits for the acknowledgements; the protocol
itself is described in :mod:`qf_lockstep.node_side`.
"""

from __future__ import annotations

from typing import Final

STEP: Final = 0.01
"""h [s]: one lockstep step, the default odometry period and control period."""
STEP_NS: Final = 10_000_000
CLOCK_TOPIC: Final = "/clock"  # sim time (rosgraph_msgs/Clock): agents and stations tick
ACK_TOPIC: Final = "/lockstep/ack"
STEP_TOPIC: Final = "/lockstep/step"
SUBSCRIBERS_TOPIC: Final = "/lockstep/subscribers"  # the clock's table of subscription counts
RECORDER_NODE: Final = "/recorder"  # restarted, it announces on ACK_TOPIC once it records
STEP_PHASE: Final = "step"  # /lockstep/step: the plants integrate
TICK_PHASE: Final = "tick"  # /clock: agents and ground stations act
STEP_TICK_PHASE: Final = "step+tick"
"""One phase per step: /clock, on which each process steps its plants, then its agents
and stations act (every quadcopter's plant and agent share a process)."""
