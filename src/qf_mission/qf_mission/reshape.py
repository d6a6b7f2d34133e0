"""In-flight reshapes and membership changes of a formation, and their checks.

A formation's slots are s_i(t) = p_VL(t) + Δ_i(t) (paper, Section 2), with the
offsets Δ_i of its members (global quadcopter numbers, in agent order) held in
a :class:`SlotTable`. A reshape from offsets Δ⁰ to Δ¹ starting at mission time
t₀ and lasting T interpolates every slot on a straight line with a smooth
profile that starts and ends at rest:

.. math::

    \\Delta_i(t) = \\Delta^0_i + \\sigma\\!\\left(\\frac{t - t_0}{T}\\right)
    (\\Delta^1_i - \\Delta^0_i), \\qquad
    \\sigma(\\tau) = 3\\tau^2 - 2\\tau^3 \\text{ clipped to } \\tau \\in [0, 1]

so the offset rate peaks at 1.5 |Δ¹_i − Δ⁰_i| / T at mid-transition.

Before a station accepts a reshape or a new member, :func:`check_transition`
samples τ = t − t₀ on a grid of step ``dt`` over [0, T] (the end included) and
refuses, naming the check, the pair of agents and the time, when

1. two slots come closer than ``min_separation`` (the distance between two
   slots does not depend on p_VL, only on the offsets);
2. a slot is at or below the ground (z <= 0) with the VL where the plan puts it;
3. the footprint of the formation overlaps the other formation's
   (:func:`~.separation.footprints_overlap`) while their height bands are less
   than ``min_altitude_separation`` apart.

Named shapes (:func:`shape_offsets`, :class:`qf_core.vocabulary.SlotShape`)
are centred on the VL at z = 0: ``triangle`` (3 slots, equilateral, pointing
east, side s), ``parallelogram`` (4 slots, 60° interior angle, side s) and the
generated shapes ``line``, ``polygon`` and ``grid`` of :func:`~.fleet.slot_offsets`
(which take s >= 5 m).

Positions are metres in the ``world`` frame (ENU, z up); times are seconds of
mission time. This module does not import rclpy.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment  # type: ignore[import-untyped]

from qf_core.vocabulary import FormationShape, SlotShape
from qf_mission.fleet import FleetError, slot_offsets
from qf_mission.geofence import Geofence
from qf_mission.separation import Footprint, footprint, footprints_overlap

OtherFormation = Callable[[float], tuple[float, Footprint] | None]
"""τ [s into the transition] -> the other formation's VL altitude [m] and footprint."""
VirtualLeaderPath = Callable[[float], np.ndarray]
"""τ [s into the transition] -> the VL position [m; world], shape (3,)."""


class ReshapeError(ValueError):
    """A reshape or membership request that cannot be flown; the message says why."""


def smooth_step(tau: np.ndarray | float) -> np.ndarray:
    """σ(τ) = 3τ² − 2τ³ on τ clipped to [0, 1] (rest to rest)."""
    t = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    return np.asarray(t * t * (3.0 - 2.0 * t))


@dataclass(frozen=True, eq=False)
class SlotTable:
    """The members of a formation and their offsets, possibly mid-reshape.

    :ivar members: global quadcopter numbers, in agent order.
    :ivar target: offsets Δ¹ the formation flies into (or holds), shape (n, 3) [m; world].
    :ivar shape: the shape in force (a :class:`SlotShape` value).
    :ivar start: offsets Δ⁰ at the start of the transition, shape (n, 3) [m; world].
    :ivar start_time: t₀ [s; mission time].
    :ivar duration: T [s]; 0: no transition (the target holds from t₀).
    """

    members: tuple[int, ...]
    target: np.ndarray
    shape: str
    start: np.ndarray
    start_time: float = 0.0
    duration: float = 0.0

    @classmethod
    def fixed(cls, members: Sequence[int], offsets: np.ndarray, shape: str) -> SlotTable:
        """A table with no transition: ``offsets`` hold from t = 0."""
        target = np.array(offsets, dtype=float).reshape(len(members), 3)
        return cls(tuple(int(m) for m in members), target, shape, target)

    def at(self, mission_time: float) -> np.ndarray:
        """Δ(t), shape (n, 3) [m; world frame] (:math:`\\Delta^0 + \\sigma (\\Delta^1 -
        \\Delta^0)`)."""
        if self.duration <= 0.0 or mission_time >= self.start_time + self.duration:
            return self.target
        s = float(smooth_step((mission_time - self.start_time) / self.duration))
        return self.start + s * (self.target - self.start)

    def reshaping(self, mission_time: float) -> bool:
        """True while the transition runs at ``mission_time`` [s] and moves a slot."""
        return (self.start_time <= mission_time < self.start_time + self.duration
                and not np.array_equal(self.start, self.target))

    def reshaped(self, target: np.ndarray, shape: str, mission_time: float,
                 duration: float) -> SlotTable:
        """This table flying from where it is at ``mission_time`` into ``target``."""
        return SlotTable(self.members, np.array(target, dtype=float), shape,
                         self.at(mission_time), mission_time, duration)

    def with_member(self, agent: int, offset: Sequence[float], mission_time: float
                    ) -> SlotTable:
        """The table with ``agent`` appended at ``offset`` (the others where they are)."""
        now = self.at(mission_time)
        added = np.vstack([now, np.asarray(offset, dtype=float).reshape(1, 3)])
        return SlotTable((*self.members, int(agent)), added, str(SlotShape.CUSTOM), added,
                         mission_time)

    def without_member(self, agent: int) -> SlotTable:
        """The table without ``agent``; a running transition goes on for the others."""
        keep = [k for k, m in enumerate(self.members) if m != agent]
        return SlotTable(tuple(self.members[k] for k in keep), self.target[keep],
                         str(SlotShape.CUSTOM), self.start[keep], self.start_time,
                         self.duration)

    def offset_of(self, agent: int, mission_time: float) -> np.ndarray | None:
        """Δ_agent(t) [m; world], None when ``agent`` is not a member."""
        if agent not in self.members:
            return None
        return self.at(mission_time)[self.members.index(agent)]


def shape_offsets(shape: str, count: int, spacing: float) -> np.ndarray:
    """Offsets of ``count`` slots in the named ``shape``, ``spacing`` apart [m; world].

    :param shape: a :class:`SlotShape` value other than custom and mission.
    :param count: number of slots (triangle: 3, parallelogram: 4).
    :param spacing: side of the shape / distance between neighbouring slots [m], > 0.
    :return: shape (count, 3), centred on the VL, z = 0.
    :raises ReshapeError: an unknown shape, a count the shape does not have, or a
        spacing that is not a finite number > 0.
    """
    if not (math.isfinite(spacing) and spacing > 0.0):
        raise ReshapeError(f'spacing: expected a finite number > 0 m, found {spacing!r}')
    named = {SlotShape.TRIANGLE: 3, SlotShape.PARALLELOGRAM: 4}
    if shape in named:
        if count != named[SlotShape(shape)]:
            raise ReshapeError(f'shape {shape}: expected a formation of '
                               f'{named[SlotShape(shape)]} agents, found {count}')
        if shape == SlotShape.TRIANGLE:  # pointing east, side s: R = s / (2 sin 60°)
            radius = spacing / math.sqrt(3.0)
            angles = 2.0 * math.pi * np.arange(3) / 3.0
            points = np.column_stack([radius * np.cos(angles), radius * np.sin(angles),
                                      np.zeros(3)])
        else:
            h = spacing * math.sqrt(3.0) / 2.0
            points = np.array([[0.0, 0.0, 0.0], [spacing, 0.0, 0.0],
                               [1.5 * spacing, h, 0.0], [0.5 * spacing, h, 0.0]])
            points[:, :2] -= points[:, :2].mean(axis=0)
        return np.asarray(points, dtype=float)
    if shape in (SlotShape.LINE, SlotShape.POLYGON, SlotShape.GRID):
        try:
            return np.array(slot_offsets(FormationShape(str(shape)), count, spacing), dtype=float)
        except FleetError as error:
            raise ReshapeError(f'shape {shape}: {error}') from None
    raise ReshapeError(f'shape: expected one of {", ".join(NAMED_SHAPES)} or empty '
                       f'(explicit offsets), found {shape!r}')


NAMED_SHAPES = (SlotShape.TRIANGLE, SlotShape.PARALLELOGRAM, SlotShape.LINE,
                SlotShape.POLYGON, SlotShape.GRID)
"""The shapes a reconfigure request may name."""


def assign_slots(current: np.ndarray, slots: np.ndarray) -> np.ndarray:
    r"""The slots of a named shape in the order of the agents now at ``current``.

    Each agent gets one slot, so that the sum of squared distances flown,
    :math:`\sum_i \|\Delta^1_{\pi(i)} - \Delta^0_i\|^2`, is least (the linear
    assignment problem; ``scipy.optimize.linear_sum_assignment``). Straight paths
    of such an assignment never cross in the plane when all move at once, so
    the named shapes are flown without the crossings :func:`check_transition` refuses.

    :param current: offsets now, shape (n, 3) [m; world].
    :param slots: the shape's slots, shape (n, 3) [m; world].
    :return: ``slots`` reordered, row i for agent i.
    """
    cost = np.sum((current[:, np.newaxis, :] - slots[np.newaxis, :, :]) ** 2, axis=2)
    rows, cols = linear_sum_assignment(cost)
    return np.asarray(slots[cols[np.argsort(rows)]], dtype=float)


def requested_offsets(shape: str, offsets: Sequence[Sequence[float]], spacing: float,
                      members: Sequence[int], current: np.ndarray | None = None
                      ) -> tuple[np.ndarray, str]:
    """The target offsets and shape name of a reconfigure request.

    :param shape: a named shape, or empty for ``offsets``.
    :param offsets: explicit offsets, one per member in agent order [m; world].
    :param spacing: spacing of a named shape [m].
    :param members: the formation's members, in agent order.
    :param current: offsets now, shape (n, 3): a named shape's slots go to the agents
        by :func:`assign_slots`; None: in the shape's own order.
    :return: (offsets shape (n, 3), shape in force).
    :raises ReshapeError: names what is wrong with the request.
    """
    if shape:
        slots = shape_offsets(shape, len(members), spacing)
        return (slots if current is None else assign_slots(current, slots)), shape
    table = np.asarray(offsets, dtype=float).reshape(-1, 3) if len(offsets) else np.zeros((0, 3))
    if table.shape[0] != len(members):
        raise ReshapeError(f'offsets: expected {len(members)} (one per agent, in the order '
                           f'{list(members)}), found {table.shape[0]}')
    if not np.all(np.isfinite(table)):
        raise ReshapeError('offsets: expected finite numbers, found NaN or inf')
    return table, str(SlotShape.CUSTOM)


@dataclass(frozen=True)
class TransitionCheck:
    """A checked transition: accepted, or the first problem found.

    :ivar reason: the check that failed, the pair of agents and the time, or
        ``ok`` with the least distance found.
    :ivar agents: the pair (or the one agent) concerned, () when accepted.
    :ivar time: τ of the problem [s into the transition], NaN when accepted.
    :ivar closest: least slot distance over the transition [m].
    """

    accepted: bool
    reason: str
    agents: tuple[int, ...] = ()
    time: float = math.nan
    closest: float = math.inf


def sample_times(duration: float, dt: float) -> np.ndarray:
    """τ = 0, dt, 2 dt, ..., T (the end always included) [s]."""
    steps = max(1, math.ceil(duration / dt - 1e-9)) if duration > 0.0 else 0
    return np.linspace(0.0, duration, steps + 1) if steps else np.zeros(1)


def check_transition(table: SlotTable, vl_path: VirtualLeaderPath, *, min_separation: float,
                     dt: float, other: OtherFormation | None = None,
                     min_altitude_separation: float = 0.0, footprint_margin: float = 0.0,
                     check_ground: bool = True, fence: Geofence | None = None,
                     span: tuple[float, float] | None = None,
                     what: str = 'the transition') -> TransitionCheck:
    """Check the transition of ``table`` over [t₀, t₀ + T] (module docstring, 1-3), and
    with a ``fence`` that every slot stays inside it.

    :param table: the table to fly, from its ``start_time``.
    :param vl_path: the VL position at τ seconds into the transition [m; world].
    :param min_separation: least distance between two slots [m].
    :param dt: sampling step of τ [s], > 0.
    :param other: the other formation at τ, None when there is none or it is unknown.
    :param min_altitude_separation: least height gap to the other formation [m].
    :param footprint_margin: margin around the slot hulls [m].
    :param check_ground: check 2 (off for a join leg, which starts on the ground).
    :param fence: the mission's geofence, None: none.
    :param span: (t₀, T) [s; mission time] to check over instead of the table's own
        transition (a goal of the virtual leader, the slots as the table has them then).
    :param what: what τ counts into, for the reasons.
    :return: the first problem in time (in the order 1-3 at one time), or acceptance.
    """
    start, duration = (table.start_time, table.duration) if span is None else span
    taus = sample_times(duration, dt)
    offsets = np.stack([table.at(start + tau) for tau in taus])  # (k, n, 3)
    members, n = table.members, len(table.members)
    closest = math.inf
    for k, tau in enumerate(taus):
        ok, close = _pair_problem(offsets[k], members, min_separation, float(tau))
        closest = min(closest, close)
        if ok is not None:
            return ok
        vl = np.asarray(vl_path(float(tau)), dtype=float)
        slots = vl + offsets[k]
        low = int(np.argmin(slots[:, 2])) if n else 0
        if check_ground and n and slots[low, 2] <= 0.0:
            return TransitionCheck(False, f'slot of quadcopter {members[low]} at or below '
                                   f'the ground (z = {slots[low, 2]:.3g} m) at t = +{tau:.2f} s '
                                   f'into {what}', (members[low],), float(tau), closest)
        outside = ([k for k in range(n) if not fence.contains(slots[k])]
                   if fence is not None else [])
        if outside and fence is not None:
            k = outside[0]
            return TransitionCheck(False, f'geofence: slot of quadcopter {members[k]} at '
                                   f'{np.round(slots[k], 2).tolist()} m outside the geofence '
                                   f'({fence.describe()}) at t = +{tau:.2f} s into {what}',
                                   (members[k],), float(tau), closest)
        known = other(float(tau)) if (other is not None and n) else None
        if known is not None:
            altitude, theirs = known
            ours = footprint(vl, offsets[k], footprint_margin)
            gap = max((altitude + theirs.z_low) - (vl[2] + ours.z_high),
                      (vl[2] + ours.z_low) - (altitude + theirs.z_high))
            if gap < min_altitude_separation and footprints_overlap(ours, theirs):
                return TransitionCheck(
                    False, f'altitude separation: footprint over the other formation with a '
                    f'height gap of {gap:.3g} m (min_altitude_separation '
                    f'{min_altitude_separation:g} m) at t = +{tau:.2f} s into {what}',
                    members, float(tau), closest)
    return TransitionCheck(True, f'ok: {n} slots, closest pair {closest:.3g} m, '
                           f'over {duration:g} s', closest=closest)


def _pair_problem(offsets: np.ndarray, members: Sequence[int], min_separation: float,
                  tau: float) -> tuple[TransitionCheck | None, float]:
    """The closest pair of slots at one time: a refusal when below ``min_separation``."""
    n = len(members)
    if n < 2:
        return None, math.inf
    d = np.linalg.norm(offsets[:, np.newaxis, :] - offsets[np.newaxis, :, :], axis=2)
    d[np.tril_indices(n)] = np.inf
    i, j = (int(k) for k in np.unravel_index(int(np.argmin(d)), d.shape))
    gap = float(d[i, j])
    if gap < min_separation:
        return TransitionCheck(
            False, f'min_separation: slots of quadcopters {members[i]} and {members[j]} come '
            f'{gap:.3g} m apart (min_separation {min_separation:g} m) at t = +{tau:.2f} s into '
            f'the transition', (members[i], members[j]), tau, gap), gap
    return None, gap
