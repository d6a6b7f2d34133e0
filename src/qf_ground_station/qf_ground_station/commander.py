"""One formation's virtual leader as a station commands it (pure, no rclpy).

The mission clock of a formation is ``mission_time = now - epoch`` on the node
clock; a station that takes a formation over sets the epoch from the mission
time the previous station reported, so the virtual leader continues where it
was. Every period the planned virtual-leader altitude passes the run-time
altitude guard against the other formation's last reported altitude: the
station never commands an altitude that breaks the separation (it holds and
says so); horizontal motion is never held.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .planner import (
    Footprint,
    FormationPlan,
    VirtualLeaderTrajectory,
    formation_footprint,
    safe_altitude,
)


@dataclass(frozen=True)
class VirtualLeaderCommandPlan:
    """What to send to every agent of the formation this period.

    :ivar mission_time: [s] of the formation's mission.
    :ivar position: virtual-leader position [m; world ENU] after the altitude guard.
    :ivar velocity: virtual-leader velocity [m/s; world ENU]; z is zero while the
        altitude guard holds.
    :ivar acceleration: virtual-leader acceleration [m/s²; world ENU], likewise.
    :ivar yaw: [rad].
    :ivar phase: leg phase (a :class:`qf_common.vocabulary.Phase` value), ``done``
        after the last leg.
    :ivar altitude_held: True when the guard held the altitude this period.
    :ivar reason: the guard's reason when held.
    """

    mission_time: float
    position: np.ndarray
    yaw: float
    phase: str
    altitude_held: bool
    reason: str
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    acceleration: np.ndarray = field(default_factory=lambda: np.zeros(3))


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
        self._last_safe_altitude: float | None = None
        self.last: VirtualLeaderCommandPlan | None = None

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
        return 0.0 if self.epoch is None else max(0.0, now - self.epoch)

    def altitude(self, now: float) -> float:
        """VL altitude commanded last, or planned now before the first command.

        :param now: node time [s].
        :return: the altitude [m; world z].
        """
        if self.last is not None:
            return float(self.last.position[2])
        return float(self.trajectory.sample(self.mission_time(now)).position[2])

    def footprint(self, vl_position: np.ndarray) -> Footprint:
        """Footprint of the formation's slots with its VL at ``vl_position``.

        :param vl_position: VL position [m; world frame], shape (3,).
        :return: the slots' hull in X-Y with ``footprint_margin``, and their z extent.
        """
        return formation_footprint(self.plan, vl_position, self.footprint_margin)

    def planned_footprint(self, mission_time: float) -> Footprint:
        """Footprint where the plan puts the formation at ``mission_time``.

        :param mission_time: mission time [s]; negative values count as 0.
        """
        return self.footprint(self.trajectory.sample(max(0.0, mission_time)).position)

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
        sample = self.trajectory.sample(t)
        position = np.array(sample.position, dtype=float)
        decision = safe_altitude(
            float(position[2]), self.footprint(position), other_altitude, other_footprint,
            self.min_altitude_separation, last_safe_altitude=self._last_safe_altitude,
            margin=margin, prefer_above=prefer_above,
        )
        velocity = np.array(sample.velocity, dtype=float)
        acceleration = np.array(sample.acceleration, dtype=float)
        if decision.held or decision.altitude != position[2]:
            velocity[2] = acceleration[2] = 0.0  # the commanded altitude does not follow the plan
        position[2] = decision.altitude
        self._last_safe_altitude = decision.altitude
        self.last = VirtualLeaderCommandPlan(t, position, float(sample.yaw), sample.phase,
                                             decision.held, decision.reason, velocity,
                                             acceleration)
        return self.last
