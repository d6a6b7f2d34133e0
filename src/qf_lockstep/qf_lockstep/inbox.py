"""Messages held back to the next step of lockstep sim time (pure, no rclpy).

In a lockstep run (``run_mission.py --clock lockstep``) every node acts at
the same tick t_k, so a message stamped t_k may reach a reader before or after
the reader's own work of t_k, depending on the machine. To make each result
depend on stamps only, a node puts what it receives into a :class:`StepInbox`
and, at the start of every periodic callback, releases what was stamped before
the current tick, in stamp order: data of step k is seen at step k + 1,
wherever and however fast the nodes run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

Handler = Callable[[Any, float], None]
"""Takes the message and its stamp [s; sim time] as the arrival time."""


@dataclass(order=True)
class _Held:
    stamp_ns: int
    order: int
    seq: int
    handler: Handler = field(compare=False)
    message: Any = field(compare=False)


class StepInbox:
    """Received messages waiting for the tick after their stamp."""

    def __init__(self) -> None:
        self._held: list[_Held] = []
        self._seq = 0

    def __len__(self) -> int:
        return len(self._held)

    def hold(self, stamp_ns: int, order: int, handler: Handler, message: Any) -> None:
        """Keep ``message`` until a tick after ``stamp_ns``.

        :param stamp_ns: the message's stamp [ns; sim time].
        :param order: rank of the topic among the node's inputs: messages of one
            stamp are handled by rank, then by arrival (one publisher per topic
            arrives in order).
        :param handler: called as ``handler(message, stamp_s)`` on release.
        """
        self._seq += 1
        self._held.append(_Held(stamp_ns, order, self._seq, handler, message))

    def release(self, now_ns: int) -> int:
        """Handle every message stamped before ``now_ns`` [ns], in (stamp, rank) order.

        :return: how many were handled.
        """
        due = sorted(h for h in self._held if h.stamp_ns < now_ns)
        if not due:
            return 0
        self._held = [h for h in self._held if h.stamp_ns >= now_ns]
        for held in due:
            held.handler(held.message, held.stamp_ns * 1e-9)
        return len(due)
