"""A node whose clock runs :func:`qf_core.clock_offset.own_offset` seconds ahead.

For tests of clock skew between hosts on one machine (``run_multihost.py
--clock-offset``): a namespace cannot have a system clock of its own, so the
nodes of a skewed host add the offset to every time they read from their
clock, which is every stamp they publish and every "now" of their logic. Their
timers keep the clock's rate (a skewed host's periods are as long as anyone's).
Without :data:`~qf_core.clock_offset.CLOCK_OFFSET_ENV` a node is a plain
``rclpy`` node.
"""

from __future__ import annotations

from typing import Any

from rclpy.clock import Clock
from rclpy.time import Time

from qf_core.clock_offset import own_offset
from qf_ros.lean_node import LeanNode

from .node_side import ProcessLockstep


class OffsetClock:
    """``clock``, ``offset_ns`` [ns] ahead; everything but :meth:`now` is the clock's."""

    def __init__(self, clock: Clock, offset_ns: int) -> None:
        self._clock, self._offset_ns = clock, offset_ns

    def now(self) -> Time:
        t = self._clock.now()
        return Time(nanoseconds=t.nanoseconds + self._offset_ns, clock_type=t.clock_type)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._clock, name)


class HostClockNode(LeanNode):
    """A node on the host's clock: the machine's, plus the host's offset when one is set.

    :param process_lockstep: what the nodes of a composed process share in lockstep
        (:class:`qf_lockstep.node_side.ProcessLockstep`): the node's sim clock follows the
        process's one ``/clock`` subscription. None for a node alone in its process,
        which gets one of its own (two phases: its plant or agent is elsewhere).
    :raises ValueError: when the offset variable is not a number of seconds in range.
    """

    def __init__(self, *args: Any, process_lockstep: ProcessLockstep | None = None,
                 **kwargs: Any) -> None:
        offset = own_offset()  # a bad value is refused before the node exists
        super().__init__(*args, **kwargs)
        self.process_lockstep = process_lockstep or ProcessLockstep()
        self.process_lockstep.share_clock(self)
        self._host_clock = (OffsetClock(super().get_clock(), round(offset * 1e9))
                            if offset else None)
        if offset:
            self.get_logger().warning(f"clock offset {offset:+g} s (QF_CLOCK_OFFSET)")

    def get_clock(self) -> Clock:
        clock = getattr(self, "_host_clock", None)  # rclpy asks while it builds the node
        return super().get_clock() if clock is None else clock  # type: ignore[return-value]
