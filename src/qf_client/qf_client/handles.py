"""Handles of what a script asked: a goal of a station's action, or a request to a service.

Every call of :class:`~qf_client.formation.Formation` returns once the station has
answered (accepted the goal, answered the request) and gives a handle:

* ``wait(timeout)``: until it ends; the :class:`~qf_client.outcome.Outcome`, or the
  exception of a refusal, a preemption or another abort (:func:`~qf_client.outcome.settle`),
  :class:`~qf_client.errors.GoalTimeout` after ``timeout`` [s; the run's clock];
* ``cancel()``: the formation holds where it is (a goal ends CANCELED);
* ``feedback``: the latest feedback of a goal, None before the first (and for requests);
* ``done``: whether it has ended.

The callbacks here run in the client's spinning thread (:class:`~qf_client.spinner.Spinner`)
and only store what came; ``wait`` and ``cancel`` run in the script's thread.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable
from typing import Any, Protocol

from rclpy.action import ActionClient
from rclpy.client import Client
from rclpy.task import Future

from . import conversions
from .errors import ClientError, GoalTimeout, settle
from .outcome import Ending, Feedback, Outcome
from .spinner import Spinner

ANSWER_TIMEOUT = 15.0
"""[s; wall] for a station to accept a goal, answer a request or a cancel (a loaded 2-core
host answers in milliseconds; a station taking over in seconds)."""


class Handle(Protocol):
    """What every call of a formation returns."""

    what: str
    """The call, for messages: ``formation 1 go_to``."""

    @property
    def done(self) -> bool: ...

    @property
    def feedback(self) -> Feedback | None: ...

    def wait(self, timeout: float | None = None) -> Outcome: ...

    def cancel(self) -> None: ...


def _answered(spinner: Spinner, what: str, event: threading.Event) -> None:
    """Wait for the station's answer to ``what``.

    :raises ClientError: none within :data:`ANSWER_TIMEOUT`.
    """
    if not spinner.wait_wall(event.is_set, ANSWER_TIMEOUT):
        raise ClientError(f"{what}: the station did not answer within {ANSWER_TIMEOUT:g} s")


def _timed_out(what: str, timeout: float | None, doing: str) -> GoalTimeout:
    return GoalTimeout(f"{what}: {doing} after {timeout:g} s of the run's clock; it goes on "
                       "(cancel() holds the formation)")


class GoalHandle:
    """A goal sent to an action server of a station (sent when this is built).

    :param spinner: the client's node.
    :param what: the goal, for messages.
    :param client: the action's client, its server ready.
    :param goal: the goal message.
    :raises ClientError: the station did not answer within :data:`ANSWER_TIMEOUT`.
    """

    def __init__(self, spinner: Spinner, what: str, client: ActionClient, goal: Any) -> None:
        self._spinner, self.what = spinner, what
        self._feedback: Feedback | None = None
        self._outcome: Outcome | None = None
        self._goal: Any = None  # rclpy's ClientGoalHandle, once accepted
        self._answered, self._ended = threading.Event(), threading.Event()
        spinner.call(lambda: client.send_goal_async(
            goal, feedback_callback=self._on_feedback).add_done_callback(self._on_answer))
        _answered(spinner, what, self._answered)

    def _on_feedback(self, message: Any) -> None:
        self._feedback = conversions.feedback(message.feedback)

    def _on_answer(self, future: Future) -> None:
        try:
            goal = future.result()
            if goal is None or not goal.accepted:
                self._end(conversions.rejected())
            else:
                self._goal = goal
                goal.get_result_async().add_done_callback(self._on_result)
        except Exception as error:  # said by wait()
            self._end(Outcome(Ending.ABORTED, f"not sent: {type(error).__name__}: {error}"))
        self._answered.set()

    def _on_result(self, future: Future) -> None:
        try:
            response = future.result()
            self._end(conversions.outcome(response.status, response.result))
        except Exception as error:  # said by wait()
            self._end(Outcome(Ending.ABORTED, f"no result: {type(error).__name__}: {error}"))

    def _end(self, outcome: Outcome) -> None:
        self._outcome = outcome
        self._ended.set()

    @property
    def done(self) -> bool:
        """True once the goal has ended (any ending)."""
        return self._ended.is_set()

    @property
    def feedback(self) -> Feedback | None:
        """The latest feedback; None before the first."""
        return self._feedback

    def wait(self, timeout: float | None = None) -> Outcome:
        """Wait until the goal ends.

        :param timeout: [s; the run's clock]; None: no limit.
        :return: the outcome, SUCCEEDED or CANCELED.
        :raises GoalRefused: refused by the station, with its reason.
        :raises GoalPreempted: a newer goal for the formation took over.
        :raises GoalAborted: the station gave it up for another reason.
        :raises GoalTimeout: not ended within ``timeout``; the goal goes on.
        """
        if not self._spinner.wait_run(self._ended.is_set, timeout):
            raise _timed_out(self.what, timeout, "not ended")
        assert self._outcome is not None
        return settle(self.what, self._outcome)

    def cancel(self) -> None:
        """Cancel the goal: the formation holds where it is and the goal ends CANCELED.

        Returns once the station has answered; nothing to do when the goal has ended.

        :raises ClientError: the station refused the cancel, or did not answer.
        """
        if self._ended.is_set() or self._goal is None:
            return
        answer: list[Any] = []
        answered = threading.Event()

        def on_cancel(future: Future) -> None:
            answer.append(future.result())
            answered.set()

        self._spinner.call(lambda: self._goal.cancel_goal_async().add_done_callback(on_cancel))
        _answered(self._spinner, f"{self.what} cancel", answered)
        if answer[0] is not None and conversions.cancel_refused(answer[0]):
            raise ClientError(f"{self.what}: the station refused to cancel it")


class RequestHandle:
    """A request to a station's service (sent when this is built), and the transition it
    starts, ``settle_time`` [s] long on the run's clock (a reshape; 0 for a hold).

    :param spinner: the client's node.
    :param what: the request, for messages.
    :param client: the service's client, its server ready.
    :param request: the request message.
    :param answer: (accepted, reason) of the response (:mod:`~qf_client.conversions`).
    :param settle_time: [s; the run's clock] from the answer to the end.
    :param on_cancel: what cancels it (a hold); None: nothing to cancel.
    :raises ClientError: the station did not answer within :data:`ANSWER_TIMEOUT`.
    """

    def __init__(self, spinner: Spinner, what: str, client: Client, request: Any,
                 answer: Callable[[Any], tuple[bool, str]], settle_time: float = 0.0,
                 on_cancel: Callable[[], object] | None = None) -> None:
        self._spinner, self.what = spinner, what
        self._settle_time, self._on_cancel = settle_time, on_cancel
        self._answer: tuple[bool, str] = (False, "")
        self._answered_at = 0.0  # [s; the run's clock]
        self._canceled = False
        self._answered = threading.Event()

        def on_answer(future: Future) -> None:
            try:
                self._answer = answer(future.result())
            except Exception as error:  # said by wait()
                self._answer = (False, f"no answer: {type(error).__name__}: {error}")
            self._answered_at = spinner.now()
            self._answered.set()

        spinner.call(lambda: client.call_async(request).add_done_callback(on_answer))
        _answered(spinner, what, self._answered)

    @property
    def accepted(self) -> bool:
        """True when the station accepted the request."""
        return self._answer[0]

    @property
    def done(self) -> bool:
        """True once refused, cancelled, or its transition is over."""
        return (not self.accepted or self._canceled
                or self._spinner.now() >= self._answered_at + self._settle_time)

    @property
    def feedback(self) -> Feedback | None:
        """None: a service gives no feedback."""
        return None

    def wait(self, timeout: float | None = None) -> Outcome:
        """Wait until the transition the request started is over.

        :param timeout: [s; the run's clock]; None: no limit.
        :return: SUCCEEDED with the station's words, or CANCELED.
        :raises GoalRefused: the station refused it, with its reason.
        :raises GoalTimeout: the transition is not over within ``timeout``; it goes on.
        """
        accepted, reason = self._answer
        if not accepted:
            return settle(self.what, Outcome(Ending.REFUSED, reason))
        if not self._spinner.wait_run(lambda: self.done, timeout):
            raise _timed_out(self.what, timeout, f"its {self._settle_time:g} s not over")
        return Outcome(Ending.CANCELED if self._canceled else Ending.SUCCEEDED, reason)

    def cancel(self) -> None:
        """Hold the formation where it is (a reshape's transition stops with its mission
        clock); nothing to do for a hold, or once refused or over."""
        if self._on_cancel is None or self.done:
            return
        self._on_cancel()
        self._canceled = True


def wait_all(handles: Iterable[Handle], timeout: float | None = None) -> list[Outcome]:
    """Wait for each of ``handles`` (flying at once, e.g. one per formation) in turn.

    :param timeout: for each [s; the run's clock]; None: no limit.
    :return: their outcomes, in order.
    :raises ClientError: the first exception of a ``wait()`` (:meth:`GoalHandle.wait`).
    """
    return [handle.wait(timeout) for handle in handles]
