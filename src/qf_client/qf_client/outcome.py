"""How a goal or request ended, and what a handle's ``wait()`` makes of it (pure, no rclpy).

The station's semantics (docs/interfaces.md):

========================== ============================================ ===================
the goal                   the action's end                             ``wait()``
========================== ============================================ ===================
flown to its end           SUCCEEDED, ``success`` true                  returns, SUCCEEDED
cancelled (``cancel()``)   CANCELED: the formation holds where it is    returns, CANCELED
refused by a check         ABORTED, message ``refused: <reason>``       raises GoalRefused
preempted by a newer goal  ABORTED, message ``preempted ...``           raises GoalPreempted
given up otherwise         ABORTED, the station's message               raises GoalAborted
========================== ============================================ ===================

A refused goal is accepted and aborted at once, so the refusal comes with the result,
never at the call. The exceptions are in :mod:`qf_client.errors`, and
:func:`qf_client.errors.settle` raises them.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Final

Point3 = tuple[float, float, float]
"""A position [m; world frame, ENU, z up]."""

REFUSED_PREFIX: Final = "refused: "
"""How the message of a refused goal starts; the station's reason follows."""
PREEMPTED_PREFIX: Final = "preempted"
"""How the message of a goal a newer one took over starts."""


class Ending(StrEnum):
    """How a goal or request ended."""

    SUCCEEDED = "succeeded"
    """Flown to its end (a request: accepted, and its transition flown)."""
    CANCELED = "canceled"
    """Cancelled: the formation holds where it was."""
    REFUSED = "refused"
    """A check of the station failed; nothing was flown."""
    PREEMPTED = "preempted"
    """A newer goal for the formation took over."""
    ABORTED = "aborted"
    """The station gave it up for another reason (its message says which)."""


@dataclass(frozen=True)
class Outcome:
    """The end of a goal or request.

    :ivar ending: how it ended.
    :ivar message: the station's words (``reached``, the reason of a refusal, ...).
    :ivar position: virtual-leader position when it ended [m; world frame]; None for a
        request answered by a service (reshape, hold, land all).
    """

    ending: Ending
    message: str = ""
    position: Point3 | None = None

    @property
    def succeeded(self) -> bool:
        """True when flown (or, for a request, accepted and flown) to its end."""
        return self.ending == Ending.SUCCEEDED


@dataclass(frozen=True)
class Feedback:
    """The latest feedback of a goal.

    :ivar leader_position: virtual-leader position [m; world frame, ENU].
    :ivar distance_left: distance the virtual leader has left on the goal [m] (land: the
        height of the highest member).
    :ivar formation_rms_error: RMS of the quadcopters' distances from their slots [m]
        (NaN before the first status).
    :ivar mission_time: the formation's mission time [s; the run's clock].
    """

    leader_position: Point3
    distance_left: float
    formation_rms_error: float
    mission_time: float


def aborted_ending(message: str) -> Ending:
    """What an aborted goal's message says it was: refused, preempted, or else aborted."""
    if message.startswith(REFUSED_PREFIX):
        return Ending.REFUSED
    if message.startswith(PREEMPTED_PREFIX):
        return Ending.PREEMPTED
    return Ending.ABORTED


def refusal_reason(message: str) -> str:
    """The station's reason in the message of a refused goal (the prefix taken off)."""
    return message.removeprefix(REFUSED_PREFIX).strip() or "no reason given"
