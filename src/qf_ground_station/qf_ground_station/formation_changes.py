"""Reshapes and membership changes a station flies (pure, no rclpy).

A station changes its formation's :class:`qf_mission.reshape.SlotTable` only
after :func:`qf_mission.reshape.check_transition` has passed on the change:

* **reshape** (service ``reconfigure``): every slot flies from where it is now
  to the requested shape over ``duration``;
* **join** (service ``membership``, ``add``): a quadcopter that is not in use
  anywhere in the mission gets a slot. Its slot starts where the quadcopter is
  (its reported start, relative to the VL) and flies to the requested offset
  over ``join_duration`` (its join leg); the other slots stay where they are;
* **leave** (``remove``, also while a transition runs, the others' going on):
  the quadcopter leaves the table at once, so the
  commands stop naming it; an agent that is not among a command's members
  lands (:mod:`qf_agent.guidance`), and the station keeps its uplink until it
  reports ``landed``, then drops it.

One change at a time: a request while a transition runs is refused, and so is a
reshape or join while an operator's hold or land stops the virtual leader. The
refusals name the check, the agents and the time. Positions are metres in the
``world`` frame (ENU), times seconds of mission time.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from qf_mission import Mission, Vector3
from qf_mission.reshape import (
    OtherFormation,
    ReshapeError,
    SlotTable,
    TransitionCheck,
    check_transition,
    requested_offsets,
)

from .commander import FormationCommander


@dataclass(frozen=True)
class ReshapeRequest:
    """A ``Reconfigure`` request.

    :param shape: a named shape, or empty for ``offsets``.
    :param offsets: explicit offsets in agent order [m; world].
    :param spacing: spacing of a named shape [m].
    :param duration: of the transition [s].
    """

    shape: str
    offsets: tuple[Vector3, ...]
    spacing: float
    duration: float


@dataclass(frozen=True)
class MembershipRequest:
    """A ``Membership`` request.

    :param agent: the quadcopter (global number).
    :param action: ``add`` or ``remove`` (any other word is refused).
    :param offset: its slot's offset, to add it [m; world].
    :param start: where it is, to add it [m; world].
    """

    agent: int
    action: str
    offset: Vector3
    start: Vector3


def refuse(reason: str) -> TransitionCheck:
    """A refusal that is not about a pair of agents."""
    return TransitionCheck(False, reason)


class FormationChanges:
    """Checks and applies reshapes, joins and leaves of one station's own formation.

    :param mission: the validated mission.
    :param commander: the commander of the station's own formation.
    :param join_duration: the join leg of a new member [s], > 0.
    """

    def __init__(self, mission: Mission, commander: FormationCommander,
                 join_duration: float) -> None:
        self.mission, self.commander = mission, commander
        self.join_duration = join_duration
        self.leaving: set[int] = set()

    def _ready(self, now: float) -> TransitionCheck | None:
        c = self.commander
        if not c.started:
            return refuse(f"formation {c.plan.id} is not commanded by this station now "
                          "(mission not started, or in standby)")
        if c.hold is not None:  # a transition would never end on a stopped clock
            return refuse(f"formation {c.plan.id} is in {c.hold.phase} (an operator's "
                          f"{c.hold.phase} since mission time {c.hold.mission_time:.2f} s)")
        t = c.mission_time(now)
        if c.slots.reshaping(t):
            end = c.slots.start_time + c.slots.duration
            return refuse(f"a transition runs until mission time {end:.2f} s "
                          f"(now {t:.2f} s); one change at a time")
        return None

    def _check(self, table: SlotTable, other: OtherFormation | None,
               check_ground: bool = True) -> TransitionCheck:
        c, m = self.commander, self.mission
        start = table.start_time
        return check_transition(
            table, lambda tau: c.trajectory.sample(start + tau).position,
            min_separation=m.min_separation, dt=m.sample_dt, other=other,
            check_ground=check_ground,
            min_altitude_separation=m.min_altitude_separation,
            footprint_margin=m.footprint_margin)

    def reshape(self, request: ReshapeRequest, now: float,
                other: OtherFormation | None) -> TransitionCheck:
        """Check ``request`` from mission time now; fly it when it passes.

        :param now: [s; node clock].
        :param other: the other formation over the transition, None if unknown.
        """
        problem = self._ready(now)
        if problem is not None:
            return problem
        if not (math.isfinite(request.duration) and request.duration > 0.0):
            return refuse(f"duration: expected a finite number > 0 s, found "
                          f"{request.duration!r}")
        c = self.commander
        try:
            target, shape = requested_offsets(request.shape, request.offsets, request.spacing,
                                              c.slots.members, c.slots.at(c.mission_time(now)))
        except ReshapeError as error:
            return refuse(str(error))
        table = c.slots.reshaped(target, shape, c.mission_time(now), request.duration)
        check = self._check(table, other)
        if check.accepted:
            c.slots = table
        return check

    def add(self, agent: int, offset: Vector3, start: Vector3, now: float,
            in_use: Callable[[int], str | None], other: OtherFormation | None
            ) -> TransitionCheck:
        """Take ``agent`` in at ``offset``, its join leg from ``start``.

        :param agent: global quadcopter number.
        :param offset: its slot offset Δ [m; world].
        :param start: where it is now [m; world].
        :param in_use: who uses a number (e.g. ``formation 1``), None when free.
        """
        user = in_use(agent)
        if user is not None:
            return refuse(f"quadcopter {agent} is in use ({user})")
        problem = self._ready(now)
        if problem is not None:
            return problem
        if not all(math.isfinite(v) for v in (*offset, *start)):
            return refuse("offset and start: expected finite numbers, found NaN or inf")
        c = self.commander
        t = c.mission_time(now)
        vl = np.asarray(c.trajectory.sample(t).position, dtype=float)
        table = c.slots.with_member(agent, np.asarray(start) - vl, t)
        target = table.target.copy()
        target[-1] = offset
        table = SlotTable(table.members, target, table.shape, table.start, t,
                          self.join_duration)
        if vl[2] + offset[2] <= 0.0:
            return refuse(f"offset: the slot of quadcopter {agent} would be at or below the "
                          f"ground (z = {vl[2] + offset[2]:.3g} m) at mission time {t:.2f} s")
        check = self._check(table, other, check_ground=False)  # the join leg starts on it
        if check.accepted:
            c.slots = table
        return check

    def remove(self, agent: int, now: float) -> TransitionCheck:
        """Release ``agent``: it leaves the table; it lands and is dropped once landed."""
        c = self.commander
        if agent not in c.slots.members:
            return refuse(f"quadcopter {agent} is not a member of formation {c.plan.id} "
                          f"(members {list(c.slots.members)})")
        if not c.started:
            return refuse(f"formation {c.plan.id} is not commanded by this station now "
                          "(mission not started, or in standby)")
        c.slots = c.slots.without_member(agent)  # also during a transition: it may abort a join
        self.leaving.add(agent)
        return TransitionCheck(True, f"quadcopter {agent} released: it lands, then is dropped")

    def landed(self, agent: int) -> bool:
        """A leaving agent reported landed: True when it is dropped now."""
        if agent in self.leaving:
            self.leaving.discard(agent)
            return True
        return False


def in_use_by(mission: Mission, tables: Iterable[tuple[int, Sequence[int]]],
              agent: int) -> str | None:
    """Who uses quadcopter number ``agent``: a formation of the mission or of a table."""
    for number, members in tables:
        if agent in members:
            return f"a member of formation {number}"
    for plan in mission.formations:
        if agent in plan.agent_ids:
            return f"in the mission file, formation {plan.id}"
    return None
