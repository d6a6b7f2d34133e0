"""One formation's virtual leader as a station commands it (pure, no rclpy).

The mission clock of a formation is ``mission_time = now - epoch`` on the node
clock; a station that takes a formation over sets the epoch from the mission
time the previous station reported, so the virtual leader continues where it
was. Every period the planned virtual-leader altitude passes the run-time
altitude guard against the other formation's last reported altitude: the
station never commands an altitude that breaks the separation (it holds and
says so); horizontal motion is never held.

The formation's members and their offsets Δ_i(t) are the commander's
:class:`qf_mission.reshape.SlotTable` (the mission's offsets at first): every
command carries the offsets in force, so a reshape or a change of members
reaches the agents with the command, relays included, and the footprint of the
altitude guard is that of the slots in force. A ``reshape`` leg of the plan
(checked when the mission was loaded) starts its transition when the mission
clock reaches it, from the slots where they are then; it is skipped, and said
so in :attr:`VirtualLeaderCommandPlan.reason`, when the members have changed
since the mission file (the leg's offsets are for its agents).

An operator's goal (:meth:`FormationCommander.fly`, :mod:`qf_mission.goals`) replaces
the rest of the plan by its own legs from the mission time it arrives at; a formation
with ``plan: interactive`` flies goals only, and is not started before its first.

An operator's hold or land (:class:`LeaderHold`) stops the virtual leader where it
was last commanded, at rest, under the same altitude guard. A hold also stops the
mission clock, so the heartbeat's mission time names the held point of the plan
and a station that takes the formation over holds it there too; a land lets the
clock run (the run's end and its scripted faults come on time), the agents land
from where they are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from qf_core.vocabulary import Phase, SlotShape
from qf_mission import (
    Footprint,
    FormationPlan,
    VirtualLeaderTrajectory,
    footprint,
    formation_footprint,
    safe_altitude,
)
from qf_mission.goals import Goal
from qf_mission.reshape import SlotTable


@dataclass(frozen=True)
class VirtualLeaderCommandPlan:
    """What to send to every agent of the formation this period.

    :ivar mission_time: [s] of the formation's mission.
    :ivar position: virtual-leader position [m; world ENU] after the altitude guard.
    :ivar velocity: virtual-leader velocity [m/s; world ENU]; z is zero while the
        altitude guard holds.
    :ivar acceleration: virtual-leader acceleration [m/s²; world ENU], likewise.
    :ivar yaw: [rad].
    :ivar phase: leg phase (a :class:`qf_core.vocabulary.Phase` value), ``done``
        after the last leg.
    :ivar altitude_held: True when the guard held the altitude this period.
    :ivar reason: the guard's reason when held.
    :ivar shape: the shape in force (a :class:`~qf_core.vocabulary.SlotShape` value).
    :ivar members: the formation's quadcopters, in agent order.
    :ivar offsets: their offsets Δ_i(t) now, shape (n, 3) [m; world]; None: not sent.
    """

    mission_time: float
    position: np.ndarray
    yaw: float
    phase: str
    altitude_held: bool
    reason: str
    shape: str = ""
    members: tuple[int, ...] = ()
    offsets: np.ndarray | None = None
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    acceleration: np.ndarray = field(default_factory=lambda: np.zeros(3))


CONTINUITY: float = 0.5
"""[s] of mission time: the last command is where the virtual leader is, when it is
this recent; older (a formation just taken over), the plan is."""


@dataclass(frozen=True)
class LeaderHold:
    """Where an operator stopped the virtual leader.

    :ivar phase: :attr:`Phase.HOLD` or :attr:`Phase.LAND`.
    :ivar mission_time: the mission time it was stopped at [s].
    :ivar position: the virtual leader there [m; world ENU], shape (3,).
    :ivar yaw: [rad].
    """

    phase: Phase
    mission_time: float
    position: np.ndarray
    yaw: float


class FormationCommander:
    """Drives one formation's virtual leader on the station's clock.

    :param plan: the formation's validated plan.
    :param min_altitude_separation: vertical gap to keep to the other formation [m].
    :param footprint_margin: margin around the slot hull when testing overlap [m].
    :ivar epoch: node time at mission time 0 [s]; None while not started.
    :ivar last: the latest command, None before the first.
    """

    def __init__(self, plan: FormationPlan, min_altitude_separation: float,
                 footprint_margin: float) -> None:
        self.plan = plan
        self.trajectory = VirtualLeaderTrajectory(plan)
        self.min_altitude_separation = min_altitude_separation
        self.footprint_margin = footprint_margin
        self.epoch: float | None = None
        self.hold: LeaderHold | None = None
        self._last_safe_altitude: float | None = None
        self.last: VirtualLeaderCommandPlan | None = None
        self.slots = SlotTable.fixed(plan.agent_ids, plan.offsets, SlotShape.MISSION)
        self._reshapes = [leg for leg in plan.legs if leg.phase == Phase.RESHAPE]
        self.goal: Goal | None = None  # the operator's goal flown last, if any

    @property
    def started(self) -> bool:
        """True while the mission clock runs (between :meth:`start` and :meth:`stop`)."""
        return self.epoch is not None

    def start(self, now: float, mission_time: float = 0.0) -> None:
        """Run the mission clock from ``mission_time`` at node time ``now``.

        Sets ``epoch = now - max(0, mission_time)``.

        :param now: node time [s].
        :param mission_time: mission time to continue from [s]; 0 for a fresh start,
            the previous station's reported mission time for a takeover or resume.
        """
        self.epoch = now - max(0.0, mission_time)

    def stop(self) -> None:
        """Stop commanding (hand-back or yield); the clock restarts on the next start."""
        self.epoch = None

    def mission_time(self, now: float) -> float:
        """Mission time ``max(0, now - epoch)`` [s]; 0 while not started.

        :param now: node time [s].
        """
        if self.hold is not None and self.hold.phase == Phase.HOLD:
            return self.hold.mission_time  # the clock stops while held
        return 0.0 if self.epoch is None else max(0.0, now - self.epoch)

    def fly(self, goal: Goal, now: float) -> None:
        """Fly an operator's ``goal`` (:mod:`qf_mission.goals`) from ``now`` [s; node clock]:
        its legs replace the rest of the plan (reshape legs included); a hold or land ends
        and the mission clock runs on from where it stood (0 before the first goal)."""
        t = self.mission_time(now)
        self.epoch = now - t
        self.hold = None
        self.trajectory = goal.trajectory
        self._reshapes = []
        self.goal = goal

    @property
    def on_ground(self) -> bool:
        """True before the first command and after an operator's land (the formation is
        on the ground, or going down to it)."""
        return not self.started or (self.hold is not None and self.hold.phase == Phase.LAND)

    def leader(self, now: float) -> tuple[np.ndarray, float]:
        """Where the virtual leader is at ``now`` [s]: the last command, or the plan (the
        ground point of an interactive formation before its first goal) [m; world], and
        its yaw [rad]."""
        if self.last is not None and self.started:
            return self.last.position.copy(), float(self.last.yaw)
        sample = self.trajectory.sample(self.mission_time(now))
        return np.array(sample.position, dtype=float), float(sample.yaw)

    def hold_here(self, phase: Phase, now: float) -> None:
        """Stop the virtual leader where it is at ``now`` [s; node clock] (module docstring).

        Where it is: the last command when it is recent, else the plan at the mission
        time now (its altitude the guard's last). A land after a hold runs the mission
        clock on from the held time.
        """
        t = self.mission_time(now)
        last = self.last
        if last is not None and abs(last.mission_time - t) <= CONTINUITY:
            position, yaw = last.position.copy(), last.yaw
        else:
            sample = self.trajectory.sample(t)
            position, yaw = np.array(sample.position, dtype=float), float(sample.yaw)
            if self._last_safe_altitude is not None:
                position[2] = self._last_safe_altitude
        self.hold_at(phase, t, position, yaw, now)

    def hold_at(self, phase: Phase, mission_time: float, position: np.ndarray, yaw: float,
                now: float) -> None:
        """Stop the virtual leader at ``position`` [m; world] and ``yaw`` [rad], the plan's
        ``mission_time`` [s] (another station's hold, taken over)."""
        if phase == Phase.LAND and self.epoch is not None:
            self.epoch = now - mission_time  # the clock runs on from here
        self.hold = LeaderHold(phase, mission_time, np.asarray(position, dtype=float).copy(),
                               yaw)

    def held_where(self, mission_time: float, altitude: float) -> tuple[np.ndarray, float]:
        """The plan's virtual leader at ``mission_time`` [s] at ``altitude`` [m; world z],
        and its yaw [rad]: where a formation held at that mission time is."""
        sample = self.trajectory.sample(mission_time)
        position = np.array(sample.position, dtype=float)
        if math.isfinite(altitude):
            position[2] = altitude
        return position, float(sample.yaw)

    def altitude(self, now: float) -> float:
        """VL altitude commanded last, or planned now before the first command.

        :param now: node time [s].
        :return: the altitude [m; world z].
        """
        if self.last is not None:
            return float(self.last.position[2])
        return float(self.trajectory.sample(self.mission_time(now)).position[2])

    def footprint(self, vl_position: np.ndarray, mission_time: float | None = None
                  ) -> Footprint:
        """Footprint of the formation's slots with its VL at ``vl_position``.

        :param vl_position: VL position [m; world frame], shape (3,).
        :param mission_time: when [s], for the offsets in force then; None: those of
            the last command (the mission's before the first).
        :return: the slots' hull in X-Y with ``footprint_margin``, and their z extent.
        """
        if mission_time is None:
            mission_time = self.last.mission_time if self.last is not None else 0.0
        offsets = self.slots.at(mission_time)
        if not len(offsets):
            return formation_footprint(self.plan, vl_position, self.footprint_margin)
        return footprint(vl_position, offsets, self.footprint_margin)

    def planned_footprint(self, mission_time: float) -> Footprint:
        """Footprint where the plan puts the formation at ``mission_time``.

        :param mission_time: mission time [s]; negative values count as 0.
        """
        t = max(0.0, mission_time)
        return self.footprint(self.trajectory.sample(t).position, t)

    def command(self, now: float, other_altitude: float | None,
                other_footprint: Footprint | None, margin: float = 0.0,
                prefer_above: bool = True) -> VirtualLeaderCommandPlan:
        """The virtual leader to command now, after the altitude guard.

        :param now: node time [s].
        :param other_altitude: the other formation's last reported VL altitude
            [m; world z], None when unknown (no peer heard).
        :param other_footprint: its footprint, None when unknown (treated as overlapping).
        :param margin: extra vertical gap for the other's motion since its report [m].
        :param prefer_above: side to take when level with the other formation; the
            two stations must pass opposite values so they never pick the same side.
        :return: the command, also kept as :attr:`last`.
        """
        t = self.mission_time(now)
        skipped = self._start_reshape_legs(t)
        sample = self.trajectory.sample(t)
        position = np.array(sample.position, dtype=float)
        yaw, phase = float(sample.yaw), str(sample.phase)
        velocity = np.array(sample.velocity, dtype=float)
        acceleration = np.array(sample.acceleration, dtype=float)
        if self.hold is not None:  # at rest where the operator stopped it
            position, yaw, phase = self.hold.position.copy(), self.hold.yaw, self.hold.phase
            velocity, acceleration = np.zeros(3), np.zeros(3)
        decision = safe_altitude(
            float(position[2]), self.footprint(position, t), other_altitude, other_footprint,
            self.min_altitude_separation, last_safe_altitude=self._last_safe_altitude,
            margin=margin, prefer_above=prefer_above,
        )
        if decision.held or decision.altitude != position[2]:
            velocity[2] = acceleration[2] = 0.0  # the commanded altitude does not follow the plan
        position[2] = decision.altitude
        self._last_safe_altitude = decision.altitude
        self.last = VirtualLeaderCommandPlan(t, position, yaw, phase,
                                             decision.held, decision.reason or skipped,
                                             self.slots.shape, self.slots.members,
                                             self.slots.at(t), velocity, acceleration)
        return self.last

    def adopt(self, slots: SlotTable, mission_time: float) -> None:
        """Fly ``slots`` (another station's) from ``mission_time`` [s]; the reshape legs
        before it are already in them."""
        self.slots = slots
        self._reshapes = [leg for leg in self._reshapes if leg.start_time > mission_time]

    def _start_reshape_legs(self, mission_time: float) -> str:
        """Start the transition of every reshape leg the mission clock has reached.

        :return: why a leg was skipped, empty when none was.
        """
        skipped = ""
        while self._reshapes and self._reshapes[0].start_time <= mission_time:
            leg = self._reshapes.pop(0)
            if self.slots.members != self.plan.agent_ids:
                skipped = (f"reshape leg at {leg.start_time:g} s skipped: members "
                           f"{list(self.slots.members)} are not the mission's")
                continue
            self.slots = self.slots.reshaped(np.array(leg.offsets), leg.shape,
                                             leg.start_time, leg.duration)
        return skipped
