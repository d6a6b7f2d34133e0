"""The operator's goals of the formations a station commands (pure, no rclpy).

Each formation has at most one goal running. A goal arrives from the station's
actions (:class:`~qf_core.vocabulary.StationAction`), is checked
(:func:`qf_mission.goals.check_goal`: peak speed, ground, separation within the
formation, geofence, height separation from the other formation) and, when it
passes, flown from the mission time it arrived at; it preempts the goal that ran.
A goal ends:

* ``succeeded``: takeoff, go_to and follow_path once the virtual leader (VL) has
  flown the goal's legs and the formation's RMS slot error is within
  ``goal_tolerance`` (at once when the station hears no member: a formation it
  covers for its peer); land once every member reports ``landed`` (a covered
  formation's: once the landing is ordered, and the message says so);
* ``aborted``: preempted by a newer goal; the formation held or landed by another
  command (the ``hold`` service, ``/qf/land_all``); no longer commanded by this
  station (a hand-back); the formation did not settle within
  ``goal_settle_timeout`` after the VL arrived;
* ``canceled``: the operator cancelled it; the formation holds where it is.

The formation RMS error is ``sqrt(mean_i |p_i - (p_VL + Δ_i)|²)`` over the members
whose position the station has heard [m]. Times are seconds on the node clock
(``now``) or of the formation's mission.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from qf_core.vocabulary import AgentMode, Phase, StationAction
from qf_mission import Mission
from qf_mission.goals import GoalError, check_goal, path_goal, takeoff_goal
from qf_mission.reshape import OtherFormation, TransitionCheck

from .commander import FormationCommander

Vector3 = tuple[float, float, float]


class GoalOutcome(StrEnum):
    """How a goal ended (the action's terminal status)."""

    SUCCEEDED = "succeeded"
    ABORTED = "aborted"
    CANCELED = "canceled"


REFUSED = "refused: "
"""The start of the message of a goal refused by its checks (ended ``aborted``)."""
PREEMPTED = "preempted"
"""The start of the message of a goal ended by a newer one."""


@dataclass(frozen=True)
class GoalRequest:
    """What an action's goal asks (the fields its type has; the others unused).

    :param action: which action.
    :param height: takeoff height [m; world z].
    :param duration: takeoff climb [s]; 0: ``takeoff_duration``.
    :param waypoints: go_to (one) or follow_path points [m; world].
    :param yaw: go_to yaw [rad]; NaN: keep the VL's.
    :param speed: cruise speed [m/s]; 0: ``goal_speed``.
    """

    action: StationAction
    height: float = 0.0
    duration: float = 0.0
    waypoints: tuple[Vector3, ...] = ()
    yaw: float = math.nan
    speed: float = 0.0


@dataclass(frozen=True)
class GoalProgress:
    """A goal now: its feedback, and its end once it has one.

    :param leader_position: the VL [m; world], shape (3,).
    :param distance_left: VL path left (takeoff: the largest member distance from
        its slot; land: the highest member's height) [m].
    :param formation_rms_error: [m], NaN when no member is heard.
    :param mission_time: [s].
    :param outcome: None while it runs.
    :param message: what happened, for the result.
    """

    leader_position: np.ndarray
    distance_left: float
    formation_rms_error: float
    mission_time: float
    outcome: GoalOutcome | None = None
    message: str = ""


@dataclass
class _Running:
    token: int
    request: GoalRequest
    arrived_at: float | None = None  # [s; node clock] when the VL finished the legs


@dataclass(frozen=True)
class GoalLimits:
    """The station's goal settings (:class:`~.settings.StationSettings`).

    :param goal_speed: default cruise speed [m/s].
    :param takeoff_duration: default climb [s].
    :param goal_tolerance: formation RMS error at which a goal has arrived [m].
    :param goal_settle_timeout: how long after the VL's arrival to wait for it [s].
    """

    goal_speed: float
    takeoff_duration: float
    goal_tolerance: float
    goal_settle_timeout: float


class GoalRunner:
    """The goals of the formations of one station.

    :param mission: the validated mission.
    :param commanders: the station's commanders (own formation and peer's).
    :param limits: the goal settings.
    :param commanding: the formations the station commands now.
    :param other_path: the other formation over τ from ``now``
        (:meth:`~.coordination.StationCore.other_path`).
    :param positions: the own formation's members' last positions [m; world].
    :param modes: their last modes (:class:`~qf_core.vocabulary.AgentMode`).
    :param own: the station's own formation (whose members it hears).
    :param land_ordered: True once ``/qf/land_all`` was heard: goals other than land
        are refused.
    """

    def __init__(self, mission: Mission, commanders: Mapping[int, FormationCommander],
                 limits: GoalLimits, commanding: Callable[[], Sequence[int]],
                 other_path: Callable[[int, float], OtherFormation | None],
                 positions: Mapping[int, Vector3], modes: Mapping[int, str],
                 own: int, land_ordered: Callable[[], bool] = lambda: False) -> None:
        self.mission, self.commanders, self.limits = mission, commanders, limits
        self._land_ordered = land_ordered
        self._commanding, self._other_path = commanding, other_path
        self._positions, self._modes, self._own = positions, modes, own
        self._running: dict[int, _Running] = {}
        self._ended: dict[int, tuple[GoalOutcome, str]] = {}  # token -> how it ended
        self._tokens = 0

    def submit(self, formation: int, request: GoalRequest,
               now: float) -> tuple[int, TransitionCheck]:
        """Check ``request`` for ``formation`` at ``now`` [s]; fly it when it passes.

        :return: the goal's token (for :meth:`progress` and :meth:`cancel`) and the
            check; a refused goal has ended already (``aborted``, :data:`REFUSED`).
        """
        self._tokens += 1
        token = self._tokens
        check = self._fly(formation, request, now)
        if not check.accepted:
            self._ended[token] = (GoalOutcome.ABORTED, REFUSED + check.reason)
            return token, check
        old = self._running.get(formation)
        if old is not None and old.token not in self._ended:
            self._end(old, GoalOutcome.ABORTED,
                      f"{PREEMPTED} by a {request.action} goal at mission time "
                      f"{self.commanders[formation].mission_time(now):.2f} s")
        self._running[formation] = _Running(token, request)
        return token, check

    def _fly(self, formation: int, request: GoalRequest, now: float) -> TransitionCheck:
        if formation not in self._commanding() or formation not in self.commanders:
            return TransitionCheck(False, f"formation {formation} is not commanded by this "
                                          "station now (standby, or the peer covers it)")
        c = self.commanders[formation]
        action = request.action
        if self._land_ordered() and action != StationAction.LAND:
            return TransitionCheck(False, "the land order (/qf/land_all) is in force: "
                                          "nothing takes off or moves on this station")
        if action == StationAction.LAND:
            if not c.started:
                return TransitionCheck(False, f"formation {formation} has not taken off")
            if not (c.hold is not None and c.hold.phase == Phase.LAND):
                c.hold_here(Phase.LAND, now)
            return TransitionCheck(True, f"formation {formation} lands where it is")
        t = c.mission_time(now)
        vl, yaw = c.leader(now)
        if action != StationAction.TAKEOFF and c.on_ground:
            return TransitionCheck(False, f"formation {formation} is on the ground; "
                                          "take it off first (takeoff)")
        try:
            if action == StationAction.TAKEOFF:
                duration = request.duration or self.limits.takeoff_duration
                goal = takeoff_goal(c.plan, t, vl, yaw, request.height, duration,
                                    on_ground=c.on_ground)
            else:
                speed = request.speed or self.limits.goal_speed
                heading = yaw if math.isnan(request.yaw) else request.yaw
                goal = path_goal(action, c.plan, t, vl, heading, request.waypoints, speed)
        except GoalError as error:
            return TransitionCheck(False, str(error))
        check = check_goal(goal, self.mission, c.slots, self._other_path(formation, now))
        if check.accepted:
            c.fly(goal, now)
            end = ", ".join(f"{v:.2f}" for v in goal.end)
            check = TransitionCheck(True, f"{action} accepted: to ({end}) m by mission time "
                                          f"{goal.end_time:.2f} s ({check.reason})")
        return check

    def cancel(self, formation: int, token: int, now: float) -> TransitionCheck:
        """Cancel the goal ``token``: the formation holds where it is."""
        running = self._running.get(formation)
        if running is None or running.token != token or token in self._ended:
            return TransitionCheck(False, "the goal is not running")
        c = self.commanders[formation]
        if c.started and c.hold is None:
            c.hold_here(Phase.HOLD, now)
        x, y, z = (float(v) for v in c.leader(now)[0])
        self._end(running, GoalOutcome.CANCELED,
                  f"cancelled: held at ({x:.2f}, {y:.2f}, {z:.2f}) m")
        return TransitionCheck(True, "cancelled: the formation holds where it is")

    def _end(self, running: _Running, outcome: GoalOutcome, message: str) -> None:
        self._ended[running.token] = (outcome, message)

    def progress(self, formation: int, token: int, now: float) -> GoalProgress:
        """Feedback of goal ``token`` at ``now`` [s], its outcome once it has ended."""
        c = self.commanders[formation]
        vl = c.leader(now)[0]
        t = c.mission_time(now)
        rms, worst, highest = self._errors(formation, c, t)
        ended = self._ended.get(token)
        if ended is None:
            running = self._running.get(formation)
            if running is not None and running.token == token:
                ended = self._judge(formation, running, c, now, rms, highest)
        action = self._request(formation, token)
        if action == StationAction.LAND:
            left = highest
        elif action == StationAction.TAKEOFF and c.goal is not None and t < c.goal.end_time:
            left = worst
        elif c.goal is not None:
            left = c.goal.distance_left(t, vl)
        else:
            left = math.nan
        outcome, message = ended if ended is not None else (None, "")
        return GoalProgress(vl, float(left), rms, t, outcome, message)

    def _request(self, formation: int, token: int) -> StationAction | None:
        running = self._running.get(formation)
        return running.request.action if running is not None and running.token == token \
            else None

    def _judge(self, formation: int, running: _Running, c: FormationCommander, now: float,
               rms: float, highest: float) -> tuple[GoalOutcome, str] | None:
        action = running.request.action
        if formation not in self._commanding():
            self._end(running, GoalOutcome.ABORTED,
                      f"formation {formation} is no longer commanded by this station")
        elif action == StationAction.LAND:
            if c.hold is None or c.hold.phase != Phase.LAND:
                self._end(running, GoalOutcome.ABORTED, "the landing was stopped")
            elif formation != self._own:  # covering the peer's: its members are not heard
                self._end(running, GoalOutcome.SUCCEEDED,
                          "landing: every member descends where it is (this station covers "
                          "the formation and does not hear its members land)")
            elif self._landed(formation, c):
                self._end(running, GoalOutcome.SUCCEEDED, "landed")
        elif c.hold is not None:
            self._end(running, GoalOutcome.ABORTED,
                      f"the formation was put in {c.hold.phase} by another command")
        elif c.goal is not None and c.mission_time(now) >= c.goal.end_time:
            if running.arrived_at is None:
                running.arrived_at = now
            if math.isnan(rms) or rms <= self.limits.goal_tolerance:
                x, y, z = (float(v) for v in c.goal.end)
                self._end(running, GoalOutcome.SUCCEEDED,
                          f"reached ({x:.2f}, {y:.2f}, {z:.2f}) m"
                          + ("" if math.isnan(rms) else f", formation RMS error {rms:.2f} m"))
            elif now - running.arrived_at > self.limits.goal_settle_timeout:
                self._end(running, GoalOutcome.ABORTED,
                          f"the formation did not settle: RMS error {rms:.2f} m > "
                          f"goal_tolerance {self.limits.goal_tolerance:g} m "
                          f"{self.limits.goal_settle_timeout:g} s after the leader arrived")
        return self._ended.get(running.token)

    def _landed(self, formation: int, c: FormationCommander) -> bool:
        members = c.slots.members
        return bool(members) and all(self._modes.get(a) == AgentMode.LANDED for a in members)

    def _errors(self, formation: int, c: FormationCommander,
                t: float) -> tuple[float, float, float]:
        """RMS and largest slot error, and the highest member's height [m]; NaN unheard."""
        if formation != self._own or c.last is None:
            return math.nan, math.nan, math.nan
        errors, heights = [], []
        offsets = c.slots.at(t)
        for k, agent in enumerate(c.slots.members):
            p = self._positions.get(agent)
            if p is None or not all(math.isfinite(v) for v in p):
                continue
            errors.append(float(np.linalg.norm(np.asarray(p) - (c.last.position + offsets[k]))))
            heights.append(float(p[2]))
        if not errors:
            return math.nan, math.nan, math.nan
        return (float(np.sqrt(np.mean(np.square(errors)))), max(errors), max(heights))
