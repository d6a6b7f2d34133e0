"""An operator's goals as legs of the virtual leader, and their checks (pure, no rclpy).

A goal of a station's actions (``takeoff``, ``go_to``, ``follow_path``;
:class:`~qf_core.vocabulary.StationAction`) becomes legs of the formation's
virtual leader (VL) from where it is at the goal's mission time t₀, with the laws
of mission legs (:mod:`~.virtual_leader`):

* **takeoff** (height h, duration T): on the ground, a ``join`` at the formation's
  ground point raised to z = h (the VL holds there; the quadcopters climb from where
  they stand to their slots); in the air, a ``track`` straight up or down to z = h
  over T;
* **go_to** (p, yaw ψ, speed v): a ``track`` from the VL to p at cruise speed v (the
  leg's peak speed: with speed ramps of T_b it lasts ``|p - p_VL| / v + T_b``); the
  goal's yaw holds from t₀;
* **follow_path** (p₁ … p_k, v): ``track`` legs through every waypoint in turn.

A formation with feed-forward ramps its track legs' speed as its mission does
(``leader_blend``, :attr:`~.model.Leg.blend`). After the last leg the VL holds the
end point (phase ``done``) until the next goal. The legs are a
:class:`~.model.FormationPlan` of their own, chained from mission time 0 by a hover
at the goal's start up to t₀, so the commander samples them on the mission clock as
it samples a mission's plan.

Before a goal flies, :func:`check_goal` refuses it, with the reason, when a track
leg's peak speed is above ``mission.max_speed``, or on the sampled path (the slots
in force at each time): a slot at or below the ground, two slots closer than
``mission.min_separation``, a slot outside the geofence, or the formation's
footprint over the other formation's with less than ``min_altitude_separation``
between them (:func:`~.reshape.check_transition`, the checks of in-flight reshapes).

Positions are metres in the ``world`` frame (ENU, z up), times seconds of mission
time, speeds m/s, yaw radians about world z.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from qf_core.vocabulary import Phase, StationAction

from .model import FormationPlan, Leg, Mission, Vector3
from .reshape import OtherFormation, SlotTable, TransitionCheck, check_transition
from .virtual_leader import VirtualLeaderTrajectory

GOAL_CHECK_DT = 0.25
"""[s] sampling step of a goal's path check."""

MIN_LEG_LENGTH = 1e-3
"""[m] a waypoint closer than this to the previous point adds no leg."""


class GoalError(ValueError):
    """A goal that cannot be built (a field out of range); the message names it."""


@dataclass(frozen=True, eq=False)
class Goal:
    """One goal as the commander flies it.

    :ivar action: which action it came from.
    :ivar plan: the formation's plan with the goal's legs (chained from t = 0 by a
        hover at the first leg's start up to ``start_time``).
    :ivar start_time: t₀ [s; mission time].
    """

    action: StationAction
    plan: FormationPlan
    start_time: float

    @property
    def end(self) -> np.ndarray:
        """The VL once the legs are flown [m; world], shape (3,)."""
        return np.asarray(self.plan.end, dtype=float)

    @property
    def end_time(self) -> float:
        """Mission time the last leg ends [s]."""
        return self.plan.duration

    @property
    def trajectory(self) -> VirtualLeaderTrajectory:
        """The VL over the goal's plan."""
        return VirtualLeaderTrajectory(self.plan)

    def distance_left(self, mission_time: float, position: np.ndarray) -> float:
        """Path length the VL has left at ``mission_time`` [s], from ``position`` [m].

        The straight distance to the next corner plus the corners' legs after it.
        """
        legs = self.legs
        index = next((k for k, leg in enumerate(legs) if mission_time < leg.end_time),
                     len(legs) - 1)
        left = float(np.linalg.norm(np.asarray(legs[index].end) - position))
        return left + sum(math.dist(leg.start, leg.end) for leg in legs[index + 1:])

    @property
    def legs(self) -> tuple[Leg, ...]:
        """The goal's own legs (without the hover that chains them from t = 0)."""
        return tuple(leg for leg in self.plan.legs if leg.start_time >= self.start_time - 1e-9)


def _finite(values: np.ndarray, what: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(array)):
        raise GoalError(f"{what}: expected finite numbers, found {array.tolist()}")
    return array


def _track(start: np.ndarray, end: np.ndarray, time: float, speed: float,
           blend: float) -> Leg:
    """A track leg whose peak (cruise) speed is ``speed``: with ramps of T_b its duration
    is ``|end - start| / speed + T_b``, T_b at most ``|end - start| / speed``."""
    length = float(np.linalg.norm(end - start))
    ramp = min(blend, length / speed)
    duration = length / speed + ramp
    return Leg(Phase.TRACK, time, duration, _point(start), _point(end),
               speed=length / duration, blend=ramp)


def _point(p: np.ndarray) -> Vector3:
    return (float(p[0]), float(p[1]), float(p[2]))


def _goal(action: StationAction, formation: FormationPlan, t0: float, legs: list[Leg],
          yaw: float) -> Goal:
    """``legs`` from mission time ``t0`` [s] as a plan of their own, chained from t = 0 by
    a hover at the first leg's start, holding ``yaw`` [rad]."""
    first = legs[0].start
    chained = [Leg(Phase.HOVER, 0.0, t0, first, first)] if t0 > 0.0 else []
    plan = replace(formation, start=first, yaw=float(yaw), legs=tuple(chained + legs),
                   interactive=False)
    return Goal(action, plan, t0)


def takeoff_goal(formation: FormationPlan, t0: float, vl: np.ndarray, yaw: float,
                 height: float, duration: float, *, on_ground: bool) -> Goal:
    """Climb to ``height`` [m] over ``duration`` [s] from mission time ``t0`` [s].

    :param vl: the VL now [m; world] (on the ground: the point above which it rises).
    :param yaw: the VL yaw to keep [rad].
    :param on_ground: the formation is on the ground (before its first takeoff, or
        landed): the climb is a join above ``vl``; else a track straight up or down
        (a hover where the VL is, when it is at ``height`` already).
    :raises GoalError: height or duration not a finite number > 0.
    """
    if not (math.isfinite(height) and height > 0.0):
        raise GoalError(f"height: expected a finite number > 0 m, found {height!r}")
    if not (math.isfinite(duration) and duration > 0.0):
        raise GoalError(f"duration: expected a finite number > 0 s, found {duration!r}")
    here, top = _point(vl), (float(vl[0]), float(vl[1]), float(height))
    if on_ground:
        leg = Leg(Phase.JOIN, t0, duration, top, top)
    elif abs(height - vl[2]) < MIN_LEG_LENGTH:
        leg = Leg(Phase.HOVER, t0, duration, here, here)
    else:
        leg = Leg(Phase.TRACK, t0, duration, here, top, speed=abs(height - here[2]) / duration,
                  blend=min(formation.leader_blend, 0.5 * duration))
    return _goal(StationAction.TAKEOFF, formation, t0, [leg], yaw)


def path_goal(action: StationAction, formation: FormationPlan, t0: float, vl: np.ndarray,
              yaw: float, waypoints: Sequence[Sequence[float]], speed: float) -> Goal:
    """``go_to`` (one waypoint) or ``follow_path``: track legs from the VL at ``t0`` [s]
    through ``waypoints`` [m; world] at cruise ``speed`` [m/s], holding ``yaw`` [rad].

    :raises GoalError: no waypoint, a NaN or infinite coordinate, a speed not > 0, or
        a path that goes nowhere.
    """
    if not len(waypoints):
        raise GoalError("waypoints: expected at least one, found none")
    points = _finite(np.asarray([list(p) for p in waypoints], dtype=float), "waypoints")
    if points.ndim != 2 or points.shape[1] != 3:
        raise GoalError(f"waypoints: expected points (x, y, z), found shape {points.shape}")
    if not (math.isfinite(speed) and speed > 0.0):
        raise GoalError(f"speed: expected a finite number > 0 m/s, found {speed!r}")
    if not math.isfinite(yaw):
        raise GoalError(f"yaw: expected a finite angle [rad], found {yaw!r}")
    legs: list[Leg] = []
    here, time = np.asarray(vl, dtype=float), t0
    for point in points:
        if np.linalg.norm(point - here) < MIN_LEG_LENGTH:
            continue
        leg = _track(here, point, time, speed, formation.leader_blend)
        legs.append(leg)
        here, time = point, leg.end_time
    if not legs:  # already there: a goal that holds the point (and its yaw) a moment
        legs = [Leg(Phase.HOVER, t0, GOAL_CHECK_DT, _point(here), _point(here))]
    return _goal(action, formation, t0, legs, yaw)


def check_goal(goal: Goal, mission: Mission, slots: SlotTable,
               other: OtherFormation | None) -> TransitionCheck:
    """Refuse ``goal`` with the reason, or accept it (module docstring).

    :param mission: for its limits (max_speed, min_separation, min_altitude_separation,
        footprint_margin, geofence).
    :param slots: the formation's slots in force (mid-reshape or not).
    :param other: the other formation at τ seconds into the goal, None when unknown.
    """
    for leg in goal.legs:
        if leg.peak_speed > mission.max_speed + 1e-9:
            return TransitionCheck(False, f"speed: a leg's peak speed {leg.peak_speed:.3g} m/s "
                                          f"is above mission.max_speed {mission.max_speed:g} m/s")
    trajectory = goal.trajectory
    t0, duration = goal.start_time, goal.end_time - goal.start_time
    return check_transition(
        slots, lambda tau: trajectory.sample(t0 + tau).position,
        min_separation=mission.min_separation, dt=GOAL_CHECK_DT, other=other,
        min_altitude_separation=mission.min_altitude_separation,
        footprint_margin=mission.footprint_margin,
        fence=mission.geofence, span=(t0, duration), what="the goal")
