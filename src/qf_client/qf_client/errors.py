"""The exceptions of :mod:`qf_client`: one hierarchy under :class:`ClientError`.

A script that wants to stop at the first thing that went wrong catches
:class:`ClientError`; the message of each says what was asked and why it did not
happen. This module does not import rclpy.
"""

from __future__ import annotations

from .outcome import Ending, Outcome, refusal_reason


class ClientError(RuntimeError):
    """Something asked of the run did not happen; the message says what and why."""


class NotFound(ClientError):
    """A formation, an action server, a service or the run's ``/clock`` is not on the graph
    within the time given (wrong ``ROS_DOMAIN_ID``, the run not up, a station taking over)."""


class GoalTimeout(ClientError, TimeoutError):
    """A goal or request did not end within the time given; it goes on (``cancel()`` holds
    the formation)."""


class GoalAborted(ClientError):
    """The station ended a goal without flying it to its end.

    :ivar outcome: how it ended (:class:`~qf_client.outcome.Outcome`), with the station's
        message and the virtual leader's position then.
    """

    def __init__(self, what: str, outcome: Outcome) -> None:
        super().__init__(f"{what}: {outcome.message or outcome.ending}")
        self.outcome = outcome


class GoalRefused(GoalAborted):
    """The station refused the goal or request (a check failed); nothing was flown.

    :ivar reason: the station's reason, without the ``refused:`` prefix.
    """

    def __init__(self, what: str, outcome: Outcome, reason: str) -> None:
        super().__init__(what, outcome)
        self.args = (f"{what} refused: {reason}",)
        self.reason = reason


class GoalPreempted(GoalAborted):
    """A newer goal for the same formation took over before this one ended."""


def settle(what: str, outcome: Outcome) -> Outcome:
    """``outcome`` when the goal succeeded or was cancelled; else the exception of its ending.

    :param what: the goal, for the message (``formation 1 go_to``).
    :raises GoalRefused: refused by the station, with its reason.
    :raises GoalPreempted: a newer goal took over.
    :raises GoalAborted: given up for another reason.
    """
    if outcome.ending in (Ending.SUCCEEDED, Ending.CANCELED):
        return outcome
    if outcome.ending == Ending.REFUSED:
        raise GoalRefused(what, outcome, refusal_reason(outcome.message))
    if outcome.ending == Ending.PREEMPTED:
        raise GoalPreempted(what, outcome)
    raise GoalAborted(what, outcome)
