"""Separation between commanded slots and between formations, at plan time and run time.

Two requirements from the paper (Section 2): a minimum distance between agents
("to avoid collision and aerodynamic interactions"), and a safe height
separation between the formations, kept by the two ground stations sharing
their commanded altitudes.

Terms used throughout (positions [m; world frame, ENU, z up]):

*slot*
    VL position + agent offset: where an agent is commanded to be.
*footprint*
    the convex hull of a formation's slots in the X-Y plane, grown by a margin
    (``mission.footprint_margin``).  Two footprints *overlap* when the distance
    between the hulls is at most the sum of their margins.
*altitude band*
    ``[VL z + lowest offset z, VL z + highest offset z]``: the heights of a
    formation's slots.  The *vertical gap* of two formations is the distance
    between their bands (negative when the bands interleave).  With the paper's
    offsets (all z = 0) it is the difference of the VL altitudes.

Plan-time checks sample every formation's VL on one mission-time grid
(:func:`plan_times`), all formations running concurrently from t = 0; they are
called by :func:`~.checks.check_plan` and can be called again by tools.
The run-time guard :func:`safe_altitude` is called by a ground station every
command period with the peer station's last report.

This module does not import rclpy.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from qf_core.checks import all_finite, is_finite_number
from qf_mission.model import FormationPlan, Mission
from qf_mission.virtual_leader import VirtualLeaderTrajectory

Point2 = tuple[float, float]


# --------------------------------------------------------------------------
# Footprints
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class Footprint:
    """Horizontal footprint and vertical extent of a formation at one instant.

    :ivar hull: convex hull of the slots in X-Y, counter-clockwise, without
        repeated or collinear points [m; world frame]; one point for a single
        slot, two for collinear slots.
    :ivar margin: margin around the hull [m], >= 0.
    :ivar z_low: lowest slot offset z relative to the VL [m].
    :ivar z_high: highest slot offset z relative to the VL [m].
    """

    hull: tuple[Point2, ...]
    margin: float
    z_low: float = 0.0
    z_high: float = 0.0


def footprint(vl_position: Sequence[float] | np.ndarray, offsets: Sequence[Sequence[float]]
              | np.ndarray, margin: float) -> Footprint:
    """Footprint of slots ``vl_position + offsets``.

    :param vl_position: VL position, shape (3,) or (2,) [m; world frame]; only x, y used.
    :param offsets: agent offsets, shape (n, 3), n >= 1 [m; world frame].
    :param margin: footprint margin [m], finite and >= 0.
    :raises ValueError: shapes or values are not as described.
    """
    vl = np.asarray(vl_position, dtype=float)
    off = np.asarray(offsets, dtype=float)
    if vl.shape not in ((2,), (3,)) or not all_finite(vl):
        raise ValueError(f'vl_position: expected 2 or 3 finite numbers, found {vl.tolist()}')
    if off.ndim != 2 or off.shape[0] < 1 or off.shape[1] != 3 or not all_finite(off):
        raise ValueError(f'offsets: expected finite values of shape (n, 3) with n >= 1, '
                         f'found shape {off.shape}')
    if not (math.isfinite(margin) and margin >= 0.0):
        raise ValueError(f'margin: expected a finite number >= 0 m, found {margin!r}')
    hull = convex_hull(off[:, :2] + vl[:2])
    return Footprint(hull, float(margin), float(off[:, 2].min()), float(off[:, 2].max()))


def formation_footprint(formation: FormationPlan, vl_position: Sequence[float] | np.ndarray,
                        margin: float) -> Footprint:
    """Footprint of ``formation`` with its VL at ``vl_position`` [m; world frame]."""
    return footprint(vl_position, formation.offsets, margin)


def convex_hull(points: np.ndarray | Sequence[Sequence[float]]) -> tuple[Point2, ...]:
    """Convex hull of X-Y points (Andrew's monotone chain), counter-clockwise.

    :param points: shape (n, 2), n >= 1 [m].
    :return: hull vertices without repeated or collinear points.
    """
    unique = sorted({(float(x), float(y)) for x, y in np.asarray(points, dtype=float)})
    if len(unique) <= 2:
        return tuple(unique)

    def half(sequence: list[Point2]) -> list[Point2]:
        chain: list[Point2] = []
        for p in sequence:
            while len(chain) >= 2 and _cross(chain[-2], chain[-1], p) <= 0.0:
                chain.pop()
            chain.append(p)
        return chain

    lower = half(unique)
    upper = half(list(reversed(unique)))
    return tuple(lower[:-1] + upper[:-1])


def footprint_distance(a: Footprint, b: Footprint) -> float:
    """Horizontal distance between the hulls of two footprints [m], margins excluded.

    0 when the hulls touch, cross or one contains the other.
    """
    if any(_inside(p, b.hull) for p in a.hull) or any(_inside(p, a.hull) for p in b.hull):
        return 0.0
    return min(_segment_distance(p, q, r, s)
               for (p, q), (r, s) in itertools.product(_edges(a.hull), _edges(b.hull)))


def footprints_overlap(a: Footprint, b: Footprint) -> bool:
    """Whether two footprints overlap horizontally (touching counts as overlapping)."""
    return footprint_distance(a, b) <= a.margin + b.margin


def vertical_gap(own_altitude: float, own: Footprint, peer_altitude: float,
                 peer: Footprint) -> float:
    """Vertical gap between the altitude bands of two formations [m].

    :param own_altitude: own VL altitude [m; world z].
    :param own: own footprint (for its ``z_low``/``z_high``).
    :param peer_altitude: peer VL altitude [m; world z].
    :param peer: peer footprint.
    :return: ``max(peer_low - own_high, own_low - peer_high)``; negative when the
        bands interleave.
    """
    return max((peer_altitude + peer.z_low) - (own_altitude + own.z_high),
               (own_altitude + own.z_low) - (peer_altitude + peer.z_high))


def _cross(o: Point2, a: Point2, b: Point2) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _edges(hull: tuple[Point2, ...]) -> list[tuple[Point2, Point2]]:
    if len(hull) == 1:
        return [(hull[0], hull[0])]
    if len(hull) == 2:
        return [(hull[0], hull[1])]
    return [(hull[i], hull[(i + 1) % len(hull)]) for i in range(len(hull))]


def _inside(p: Point2, hull: tuple[Point2, ...]) -> bool:
    """Point inside or on a counter-clockwise convex polygon of >= 3 vertices."""
    if len(hull) < 3:
        return False
    return all(_cross(a, b, p) >= 0.0 for a, b in _edges(hull))


def _point_segment_distance(p: Point2, a: Point2, b: Point2) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    length2 = dx * dx + dy * dy
    u = 0.0 if length2 == 0.0 else ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / length2
    u = min(1.0, max(0.0, u))
    return math.hypot(p[0] - (a[0] + u * dx), p[1] - (a[1] + u * dy))


def _segment_distance(p: Point2, q: Point2, r: Point2, s: Point2) -> float:
    d1, d2 = _cross(r, s, p), _cross(r, s, q)
    d3, d4 = _cross(p, q, r), _cross(p, q, s)
    if ((d1 > 0.0 > d2) or (d1 < 0.0 < d2)) and ((d3 > 0.0 > d4) or (d3 < 0.0 < d4)):
        return 0.0
    return min(_point_segment_distance(p, r, s), _point_segment_distance(q, r, s),
               _point_segment_distance(r, p, q), _point_segment_distance(s, p, q))


# --------------------------------------------------------------------------
# Plan-time checks
# --------------------------------------------------------------------------

def plan_times(mission: Mission, dt: float) -> np.ndarray:
    """The common mission-time grid of the plan checks [s].

    ``0, dt, 2 dt, ...`` up to the mission duration, plus every leg boundary of
    every formation and the duration itself, sorted and without duplicates.

    :param mission: the mission.
    :param dt: grid step [s], a finite number (not a bool) > 0.
    :return: the grid times, sorted, shape (n,) [s].
    :raises ValueError: ``dt`` is not finite and > 0.
    """
    if not (is_finite_number(dt) and dt > 0.0):
        raise ValueError(f'dt: expected a finite time step > 0 s, found {dt!r}')
    duration = mission.duration
    grid = np.arange(0.0, duration, dt)
    boundaries = [leg.start_time for formation in mission.formations for leg in formation.legs]
    return np.unique(np.concatenate([grid, boundaries, [duration]]))


@dataclass(frozen=True)
class SlotDistance:
    """The closest approach of two commanded slots.

    :ivar distance: least slot-to-slot distance over the grid [m]; ``inf`` when
        the mission has a single agent.
    :ivar time: mission time of the closest approach [s] (earliest if tied).
    :ivar agents: the two quadcopters, or ``None`` with a single agent.
    :ivar formations: their formations, in the same order, or ``None``.
    """

    distance: float
    time: float
    agents: tuple[int, int] | None
    formations: tuple[int, int] | None


def min_slot_distance(mission: Mission, dt: float | None = None) -> SlotDistance:
    """Least distance between any two commanded slots, all formations, over the plan.

    Slots are sampled on :func:`plan_times` (all formations concurrently from
    t = 0; a finished formation holds its end point).  Slots of one formation
    keep their distance (rigid offsets), so within a formation this is the least
    offset distance.  Every pair of slots of the mission is compared, one slot
    against all later ones at once: ``|s_i(t_k) - s_j(t_k)|`` for ``j > i`` and
    every grid time ``t_k``.  Ties go to the first pair in mission order
    (formations, then agents, in file order) and to its earliest time.

    :param mission: the mission.
    :param dt: grid step [s]; ``mission.sample_dt`` when ``None``.
    :return: the closest approach, its time and the two quadcopters.
    """
    times = plan_times(mission, mission.sample_dt if dt is None else dt)
    slots = _slot_paths(mission, times)
    agents = [agent.id for formation in mission.formations for agent in formation.agents]
    formations = [formation.id for formation in mission.formations for _ in formation.agents]

    best = SlotDistance(math.inf, 0.0, None, None)
    for i in range(len(slots) - 1):
        distances = np.linalg.norm(slots[i] - slots[i + 1:], axis=2)   # (later slots, times)
        closest = distances.min(axis=1)
        later = int(np.argmin(closest))
        if closest[later] < best.distance:
            j, k = i + 1 + later, int(np.argmin(distances[later]))
            best = SlotDistance(float(distances[later, k]), float(times[k]),
                                (agents[i], agents[j]), (formations[i], formations[j]))
    return best


def _slot_paths(mission: Mission, times: np.ndarray) -> np.ndarray:
    """Every slot of the mission at ``times``, shape (agents, times, 3) [m; world frame].

    Agents in mission order: formations, then their agents, in file order.
    """
    paths = [VirtualLeaderTrajectory(formation).sample_many(times)[np.newaxis, :, :]
             + formation.offsets[:, np.newaxis, :] for formation in mission.formations]
    return np.concatenate(paths)


@dataclass(frozen=True)
class AltitudeConflict:
    """Two formations whose footprints overlap while too close in height.

    :ivar time: earliest sampled mission time of the conflict [s].
    :ivar formations: the two formation numbers, in mission order.
    :ivar vertical_gap: gap between their altitude bands then [m].
    :ivar required: the required gap, ``mission.min_altitude_separation`` [m].
    """

    time: float
    formations: tuple[int, int]
    vertical_gap: float
    required: float


def check_altitude_separation(mission: Mission, dt: float | None = None
                              ) -> AltitudeConflict | None:
    """Earliest sampled time at which two formations break the height separation.

    A conflict is a grid time at which the footprints of two formations overlap
    (:func:`footprints_overlap` with ``mission.footprint_margin``) while their
    vertical gap (:func:`vertical_gap`) is below ``mission.min_altitude_separation``.
    Every pair of formations is checked.  The vertical gaps are computed for all
    grid times at once; the footprints are built only where the gap is too small
    and the X-Y bounding boxes of the two formations' slots are not already more
    than ``2 * footprint_margin`` apart (hulls are at least as far apart as
    their bounding boxes, so those times cannot overlap).

    :param mission: the mission.
    :param dt: grid step [s]; ``mission.sample_dt`` when ``None``.
    :return: the earliest conflict over all pairs of formations (the first pair
        in mission order when two conflicts share that time), or ``None``.
    """
    times = plan_times(mission, mission.sample_dt if dt is None else dt)
    margin = mission.footprint_margin
    required = mission.min_altitude_separation
    bands = [_Band.of(formation, times) for formation in mission.formations]
    earliest: AltitudeConflict | None = None
    for a, b in itertools.combinations(bands, 2):
        za, zb = a.path[:, 2], b.path[:, 2]
        gaps = np.maximum((zb + b.low) - (za + a.high), (za + a.low) - (zb + b.high))
        box_gaps = np.maximum(b.box_low - a.box_high, a.box_low - b.box_high).max(axis=1)
        near = box_gaps <= 2.0 * margin + _EXACT_TEST_SLACK
        for k in np.flatnonzero((gaps < required) & near):
            if earliest is not None and times[k] >= earliest.time:
                break
            if footprints_overlap(footprint(a.path[k], a.offsets, margin),
                                  footprint(b.path[k], b.offsets, margin)):
                earliest = AltitudeConflict(float(times[k]), (a.formation, b.formation),
                                            float(gaps[k]), required)
                break
    return earliest


_EXACT_TEST_SLACK = 1e-6
"""[m] how much further apart than a limit a numpy pre-filter still hands a pair to
the exact test, so that rounding in the pre-filter never changes a decision."""


@dataclass(frozen=True, eq=False)
class _Band:
    """One formation sampled for the altitude check [m; world frame].

    :ivar formation: formation number.
    :ivar offsets: agent offsets, shape (n, 3).
    :ivar path: VL positions at the grid times, shape (times, 3).
    :ivar low: lowest offset z.
    :ivar high: highest offset z.
    :ivar box_low: lower X-Y corner of the slots' bounding box, shape (times, 2).
    :ivar box_high: upper X-Y corner of the slots' bounding box, shape (times, 2).
    """

    formation: int
    offsets: np.ndarray
    path: np.ndarray
    low: float
    high: float
    box_low: np.ndarray
    box_high: np.ndarray

    @classmethod
    def of(cls, formation: FormationPlan, times: np.ndarray) -> _Band:
        offsets = formation.offsets
        path = VirtualLeaderTrajectory(formation).sample_many(times)
        return cls(formation.id, offsets, path, offsets[:, 2].min(), offsets[:, 2].max(),
                   path[:, :2] + offsets[:, :2].min(axis=0),
                   path[:, :2] + offsets[:, :2].max(axis=0))


def first_close_pair(points: np.ndarray | Sequence[Sequence[float]], limit: float
                     ) -> tuple[int, int, float] | None:
    """The first two points closer than ``limit``, in the order of a pairwise scan.

    The scan takes each point ``i`` in turn against the earlier points
    ``j < i`` in order, and stops at the first ``|p_i - p_j| < limit``; each point
    is compared with all earlier ones at once.

    :param points: shape (n, d) [m].
    :param limit: the least allowed distance [m].
    :return: ``(i, j, distance)`` with ``j < i``, the distance by :func:`math.dist`
        [m]; ``None`` when no two points are closer than ``limit``.
    """
    p = np.asarray(points, dtype=float)
    for i in range(1, len(p)):
        distances = np.linalg.norm(p[:i] - p[i], axis=1)
        for j in np.flatnonzero(distances < limit + _EXACT_TEST_SLACK):
            distance = math.dist(p[i], p[j])
            if distance < limit:
                return i, int(j), distance
    return None


# --------------------------------------------------------------------------
# Run-time guard
# --------------------------------------------------------------------------

class AltitudeDecision(NamedTuple):
    """What :func:`safe_altitude` lets a station command.

    :ivar altitude: VL altitude to command now [m; world z].
    :ivar held: True when it differs from the desired altitude because of the
        peer (publish as ``GroundStationStatus.altitude_hold``).
    :ivar reason: one line for logs and ``GroundStationStatus.note``.
    """

    altitude: float
    held: bool
    reason: str


def safe_altitude(own_desired_altitude: float, own_footprint: Footprint,
                  peer_altitude: float | None, peer_footprint: Footprint | None,
                  min_separation: float, *, last_safe_altitude: float | None = None,
                  margin: float = 0.0, prefer_above: bool = True) -> AltitudeDecision:
    """Run-time altitude guard of a ground station against its peer station.

    Called every command period with the peer's last report.  When the
    footprints overlap, the own VL altitude ``a`` must keep the altitude bands at
    least ``s = min_separation + margin`` apart, i.e. stay out of the forbidden
    interval ``(lo, hi)`` with ``lo = p + peer.z_low - own.z_high - s`` and
    ``hi = p + peer.z_high - own.z_low + s`` (``p``: peer altitude), and it must
    not jump across it.  The side it must stay on is that of
    ``last_safe_altitude`` (or of the desired altitude when there is none).

    Decision, in order:

    1. no peer report (``peer_altitude is None``), or footprints apart:
       the desired altitude, not held;
    2. desired altitude outside ``(lo, hi)`` on the own side: desired, not held;
    3. ``last_safe_altitude`` still outside ``(lo, hi)``: hold it (held);
    4. otherwise (the peer came closer, or no last altitude): the edge of
       ``(lo, hi)`` on the own side (held) - the nearest altitude that is safe.

    The guard never returns an altitude inside the forbidden interval when the
    footprints overlap.  It does not know where the ground is.

    :param own_desired_altitude: VL altitude the plan wants now [m; world z].
    :param own_footprint: own footprint at the desired VL position (horizontal
        motion is never held, only altitude).
    :param peer_altitude: altitude the peer last reported
        (``GroundStationStatus.commanded_altitude``) [m; world z], ``None`` if none.
    :param peer_footprint: peer footprint at its VL position (e.g. from its plan
        at its reported mission time); ``None`` means unknown and is treated as
        overlapping.
    :param min_separation: required vertical gap, normally
        ``mission.min_altitude_separation`` [m], > 0.
    :param last_safe_altitude: altitude this guard returned last period [m], or
        ``None`` on the first call.
    :param margin: extra gap for the peer's motion since its report, e.g. its
        largest climb rate times (report age + command period) [m], >= 0.
    :param prefer_above: side to take when the own reference altitude is exactly
        midway in the forbidden interval; give the two stations opposite values.
    :return: the altitude to command, whether it is held, and why.
    :raises ValueError: a number is not finite, ``min_separation <= 0`` or ``margin < 0``.
    """
    for name, value in (('own_desired_altitude', own_desired_altitude),
                        ('min_separation', min_separation), ('margin', margin)):
        if not math.isfinite(value):
            raise ValueError(f'{name}: expected a finite number, found {value!r}')
    if min_separation <= 0.0:
        raise ValueError(f'min_separation: expected > 0 m, found {min_separation!r}')
    if margin < 0.0:
        raise ValueError(f'margin: expected >= 0 m, found {margin!r}')
    for name, optional in (('peer_altitude', peer_altitude),
                           ('last_safe_altitude', last_safe_altitude)):
        if optional is not None and not math.isfinite(optional):
            raise ValueError(f'{name}: expected a finite number or None, found {optional!r}')

    desired = float(own_desired_altitude)
    if peer_altitude is None:
        return AltitudeDecision(desired, False, 'no report from the peer station')
    if peer_footprint is not None and not footprints_overlap(own_footprint, peer_footprint):
        return AltitudeDecision(desired, False, 'footprints apart')
    peer = peer_footprint if peer_footprint is not None else Footprint(((0.0, 0.0),), 0.0)

    s = min_separation + margin
    lo = peer_altitude + peer.z_low - own_footprint.z_high - s
    hi = peer_altitude + peer.z_high - own_footprint.z_low + s

    def side(altitude: float) -> str | None:
        return 'below' if altitude <= lo else 'above' if altitude >= hi else None

    reference = desired if last_safe_altitude is None else last_safe_altitude
    own_side = side(reference)
    if own_side is None:
        middle = 0.5 * (lo + hi)
        own_side = ('above' if reference > middle or (reference == middle and prefer_above)
                    else 'below')

    if side(desired) == own_side:
        return AltitudeDecision(desired, False, 'separated from the peer')
    if last_safe_altitude is not None and side(last_safe_altitude) == own_side:
        return AltitudeDecision(float(last_safe_altitude), True,
                                f'holding {last_safe_altitude:.2f} m: {desired:.2f} m is within '
                                f'{s:.2f} m of the peer at {peer_altitude:.2f} m')
    edge = hi if own_side == 'above' else lo
    return AltitudeDecision(float(edge), True,
                            f'moving {own_side} the peer at {peer_altitude:.2f} m to {edge:.2f} m '
                            f'to keep {s:.2f} m clear (desired {desired:.2f} m)')
