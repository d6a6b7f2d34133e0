"""Generated fleet missions: F formations of N quadcopters each, as plain mission data.

The paper flies two formations and calls the scheme scalable (Sections 2 and 5).
:func:`fleet_mission` builds a mission of any number of formations of any size,
each in a regular shape, as the mapping :func:`~.mission_file.parse_mission`
accepts (``docs/mission-format.md``, "Generated fleet missions");
``tools/make_mission.py`` writes it to YAML.  Nothing is random: the same
arguments give the same mission.

Positions are in the ``world`` frame (ENU: x east, y north, z up) in metres,
times in seconds of mission time, speeds in m/s, masses in kg.  Every
coordinate is rounded to the millimetre.

Slots (:func:`slot_offsets`)
    The offsets Δ_i of a formation's N slots from its virtual leader (VL), all at
    z = 0, for a spacing s (itself rounded to the millimetre):

    * ``polygon``: slot k on a circle around the VL at the angle 2πk/N from east,
      of radius R = s' / (2 sin(π/N)), so that neighbouring slots are s' = s + 2 mm
      apart (three slots: a triangle pointing east; two: s' apart east-west; one:
      on the VL).  The 2 mm cover the rounding (a distance moves by at most
      1.42 mm), so the rounded slots are at least s apart;
    * ``grid``: c = ⌈√N⌉ columns and ⌈N/c⌉ rows, s apart, filled west to east and
      north to south, the last row centred;
    * ``line``: one column along y, s apart: abreast, across the direction of
      flight (x).

    Grid and line slots are whole multiples of s from each other (s apart exactly).

Formations
    Formation k = 1..F carries quadcopters (k-1)·N+1 .. k·N (global numbers, as
    in the paper).  The formations sit in a block of ⌈√F⌉ columns, formation 1 at
    the origin, then east and, row by row, south.  The slot bounding boxes of
    neighbouring formations are 2·footprint_margin + s apart, so their footprints
    are apart.  Every formation flies the same legs (:data:`LEGS`), translated,
    at the same time: the block moves as one rigid body, the footprints never
    overlap during the plan, and every plan has the same duration.  On top of
    that, as in the paper (formation 1 photographs from above, formation 2
    sprays low), servo formations fly ``min_altitude_separation`` higher.

Schemes and masses
    Odd formations are flown with the LQR PI servomechanism (2 kg), even ones
    with LQR PI explicit model following (3 kg), as formations 1 and 2 of the
    paper (Section 3.1).

Start positions
    On the ground (z = 0) half a spacing south of the agent's slot at the join.
    The shift is the same for every agent, so the horizontal distances between
    start points are those between the slots.

Relay graph (:func:`relay_neighbours`)
    The metric neighbourhood of eq. 1: agent i accepts relays from the agents j
    of its formation whose slots are closer than δ, ‖Δ_i − Δ_j‖₂ < δ, nearest
    first (to the millimetre; ties by number), with δ = 1.25·s
    (:func:`relay_range`).  That gives two neighbours in a polygon (one when
    N = 2), one to four in a grid, one or two in a line, none for a formation
    of one.  The agents apply eq. 1 again at
    run time with their ``neighbour_range`` parameter, which must be at least δ
    for the listed neighbours to be heard.

This module does not import rclpy.
"""

from __future__ import annotations

import math
from typing import Any, Final

from qf_core.checks import finite_number, positive_number
from qf_core.vocabulary import FleetPlan, FormationShape, Phase, Scheme
from qf_mission.model import (
    DEFAULT_MAX_SPEED,
    DEFAULT_MIN_SWEEP_PERIOD,
    DEFAULT_SAMPLE_DT,
    MISSION_NAME_PATTERN,
    Vector3,
)

MIN_SEPARATION: Final = 5.0
"""[m] ``mission.min_separation`` of a generated mission: least distance between slots."""

MIN_ALTITUDE_SEPARATION: Final = 8.0
"""[m] ``mission.min_altitude_separation``; also how much higher servo formations fly."""

FOOTPRINT_MARGIN: Final = 5.0
"""[m] ``mission.footprint_margin`` of a generated mission."""

DEFAULT_SPACING: Final = 2.0 * MIN_SEPARATION
"""[m] default distance between neighbouring slots: twice the least separation."""

RELAY_RANGE_FACTOR: Final = 1.25
"""δ of eq. 1 in spacings: beyond a grid's side (1) and a centred row's diagonal
(1.118), short of a square's diagonal (1.414), so only the nearest slots are neighbours."""

MASS: Final[dict[Scheme, float]] = {Scheme.SERVO: 2.0, Scheme.MODEL_FOLLOWING: 3.0}
"""[kg] quadcopter mass per scheme, as in the paper (Section 3.1)."""

SCHEME_ORDER: Final = (Scheme.SERVO, Scheme.MODEL_FOLLOWING)
"""Schemes by formation: formation 1 the first, formation 2 the second, and so on."""

JOIN_ALTITUDE: Final[dict[Scheme, float]] = {
    Scheme.MODEL_FOLLOWING: 10.0,
    Scheme.SERVO: 10.0 + MIN_ALTITUDE_SEPARATION,
}
"""[m] VL altitude of the join: servo formations (cameras) above model following (sprayers)."""

JOIN_DURATION: Final = 20.0
"""[s] the join: take off from half a spacing away and settle (model following: about 8 s)."""

LEG_SPEED: Final = 2.0
"""[m/s] progress speed of the track and sweep legs."""

SWEEP_AMPLITUDE: Final = 6.0
"""[m] lateral amplitude of the sweep."""

SWEEP_PERIOD: Final = 20.0
"""[s] sweep period, above ``min_sweep_period`` (15 s by default)."""

SWEEP_HALF_PERIODS: Final = 3
"""Length of the sweep in half periods: it ends on its line, 60 m on at 2 m/s."""

HOVER_DURATION: Final = 15.0
"""[s] the final hover."""

LEGS: Final[tuple[dict[str, Any], ...]] = (
    {'phase': Phase.JOIN, 'duration': JOIN_DURATION},
    {'phase': Phase.TRACK, 'by': (30.0, 0.0, 6.0), 'speed': LEG_SPEED},      # climb 6 m
    {'phase': Phase.SWEEP, 'by': (LEG_SPEED * SWEEP_HALF_PERIODS * SWEEP_PERIOD / 2.0, 0.0, 0.0),
     'speed': LEG_SPEED, 'amplitude': SWEEP_AMPLITUDE, 'period': SWEEP_PERIOD},
    {'phase': Phase.TRACK, 'by': (20.0, 0.0, -3.0), 'speed': LEG_SPEED},     # descend 3 m
    {'phase': Phase.HOVER, 'duration': HOVER_DURATION},
)
"""The plan of every formation, relative to its start: ``by`` is the leg's displacement
[m; world frame], written to the file as the absolute ``to``.  About 90 s in all."""

SHORT_LEGS: Final[tuple[dict[str, Any], ...]] = (
    {'phase': Phase.JOIN, 'duration': 12.0},
    {'phase': Phase.TRACK, 'by': (10.0, 0.0, 2.0), 'speed': LEG_SPEED},      # climb 2 m, 5 s
    {'phase': Phase.HOVER, 'duration': 10.0},
)
"""A short plan (``plan='short'``, 27 s): join, one tracking leg with a height change,
hover; long enough for model following to settle (about 8 s) after the join and
after the leg.  For tests and benchmarks of large fleets in lockstep."""

PLANS: Final[dict[FleetPlan, tuple[dict[str, Any], ...]]] = {
    FleetPlan.FULL: LEGS, FleetPlan.SHORT: SHORT_LEGS}
"""``make_mission.py --plan``: plan name -> legs."""

_POLYGON_SLACK = 0.002
"""[m] added to a polygon's side so that rounding to the millimetre keeps it >= spacing."""


class FleetError(ValueError):
    """Arguments of :func:`fleet_mission` that describe no fleet; the message names them."""


def fleet_mission(formations: int, agents: int,
                  shape: FormationShape | str = FormationShape.POLYGON,
                  spacing: float = DEFAULT_SPACING, name: str | None = None,
                  plan: FleetPlan | str = FleetPlan.FULL) -> dict[str, Any]:
    """A mission of ``formations`` formations of ``agents`` quadcopters each.

    The layout is described in the module docstring.

    :param formations: number of formations F, an integer >= 1.
    :param agents: quadcopters per formation N, an integer >= 1.
    :param shape: the formations' geometry, a :class:`FormationShape` or its word.
    :param spacing: distance between neighbouring slots [m], a finite number
        >= :data:`MIN_SEPARATION`; rounded to the millimetre.
    :param name: ``mission.name``; by default ``fleet-{F}x{N}-{shape}``.
    :param plan: a :class:`FleetPlan` or its word: ``full`` (:data:`LEGS`, about 90 s)
        or ``short`` (:data:`SHORT_LEGS`, 27 s).
    :return: the mission as :func:`~.mission_file.parse_mission` accepts it: a dict
        of plain ``dict``, ``list``, ``int``, ``float`` and ``str`` (phases and
        schemes as their words), ready for ``yaml.safe_dump``.
    :raises FleetError: an argument is out of range; the message names it and
        says what was expected and what was found.
    """
    count = _count(formations, 'formations')
    size = _count(agents, 'agents')
    form = _shape(shape)
    step = _spacing(spacing)
    title = default_name(count, size, form) if name is None else _name(name)
    if plan not in set(FleetPlan):
        raise FleetError(f'plan: expected one of {", ".join(FleetPlan)}, found {plan!r}')
    legs = PLANS[FleetPlan(plan)]

    offsets = _slot_offsets(form, size, step)
    graph = _relay_neighbours(offsets, list(range(1, size + 1)), _relay_range(step))
    gap = 2.0 * FOOTPRINT_MARGIN + step
    pitch_x = _mm(_extent(offsets, 0) + gap)
    pitch_y = _mm(_extent(offsets, 1) + gap)
    south = _mm(step / 2.0)
    columns = math.ceil(math.sqrt(count))

    entries: list[dict[str, Any]] = []
    for index in range(count):
        scheme = SCHEME_ORDER[index % len(SCHEME_ORDER)]
        row, column = divmod(index, columns)
        start = (_mm(column * pitch_x), _mm(-row * pitch_y), JOIN_ALTITUDE[scheme])
        first = index * size  # quadcopter k of the formation is number first + k
        entries.append({
            'id': index + 1,
            'scheme': str(scheme),
            'mass': MASS[scheme],
            'agents': [{'id': first + k, 'offset': list(offset),
                        'initial_position': [_mm(start[0] + offset[0]),
                                             _mm(start[1] + offset[1] - south), 0.0]}
                       for k, offset in enumerate(offsets, start=1)],
            'relay_graph': {first + k: [first + j for j in neighbours]
                            for k, neighbours in graph.items()},
            'plan': {'start': list(start), 'yaw': 0.0, 'legs': _legs(start, legs)},
        })
    return {
        'mission': {
            'name': title,
            'min_separation': MIN_SEPARATION,
            'min_altitude_separation': MIN_ALTITUDE_SEPARATION,
            'footprint_margin': FOOTPRINT_MARGIN,
            'max_speed': DEFAULT_MAX_SPEED,
            'min_sweep_period': DEFAULT_MIN_SWEEP_PERIOD,
            'sample_dt': DEFAULT_SAMPLE_DT,
        },
        'formations': entries,
        'faults': [],
    }


def default_name(formations: int, agents: int, shape: FormationShape | str) -> str:
    """``fleet-{F}x{N}-{shape}``, the default ``mission.name`` of a generated mission."""
    return f'fleet-{formations}x{agents}-{shape}'


def slot_offsets(shape: FormationShape | str, agents: int, spacing: float) -> list[Vector3]:
    """The offsets of ``agents`` slots from the VL in ``shape`` [m; world frame].

    :param shape: polygon, grid or line (module docstring).
    :param agents: number of slots N, an integer >= 1.
    :param spacing: distance between neighbouring slots [m], a finite number
        >= :data:`MIN_SEPARATION`; rounded to the millimetre.
    :return: N offsets, z = 0, each coordinate rounded to the millimetre; in the
        order of the agents (polygon counter-clockwise from east, grid and line
        from the north-west).
    :raises FleetError: an argument is out of range.
    """
    return _slot_offsets(_shape(shape), _count(agents, 'agents'), _spacing(spacing))


def relay_range(spacing: float) -> float:
    """δ of eq. 1 for a fleet of this spacing: :data:`RELAY_RANGE_FACTOR` spacings [m].

    :param spacing: distance between neighbouring slots [m].
    :return: δ [m], rounded to the millimetre.
    :raises FleetError: ``spacing`` is out of range (as for :func:`slot_offsets`).
    """
    return _relay_range(_spacing(spacing))


def relay_neighbours(offsets: list[Vector3], ids: list[int],
                     delta: float) -> dict[int, list[int]]:
    """The relay graph of one formation by eq. 1: slots closer than ``delta``.

    :param offsets: the formation's slot offsets [m; world frame].
    :param ids: the agents' global numbers, in the order of ``offsets``.
    :param delta: range δ of the metric neighbourhood [m], > 0.
    :return: ``{agent: [neighbour, ...]}`` for every agent with a neighbour, in the
        order of ``ids``; each list nearest first, distances compared to the
        millimetre and ties by number.  Agents with no slot closer than ``delta``
        are left out (they accept no relays).
    :raises FleetError: ``offsets`` and ``ids`` differ in length or ``delta`` <= 0.
    """
    if len(offsets) != len(ids):
        raise FleetError(f'ids: expected one per offset ({len(offsets)}), found {len(ids)}')
    return _relay_neighbours(offsets, ids, positive_number(delta, 'delta', FleetError))


# --------------------------------------------------------------------------
# The geometry proper, on arguments already checked
# --------------------------------------------------------------------------

def _slot_offsets(shape: FormationShape, agents: int, spacing: float) -> list[Vector3]:
    if shape == FormationShape.POLYGON:
        if agents == 1:
            return [(0.0, 0.0, 0.0)]
        radius = (spacing + _POLYGON_SLACK) / (2.0 * math.sin(math.pi / agents))
        angles = [2.0 * math.pi * k / agents for k in range(agents)]
        return [(_mm(radius * math.cos(a)), _mm(radius * math.sin(a)), 0.0) for a in angles]
    columns = 1 if shape == FormationShape.LINE else math.ceil(math.sqrt(agents))
    rows = math.ceil(agents / columns)
    # Whole multiples of the spacing from the north-west slot, less a common
    # millimetre shift that centres the block on the VL: distances stay exact.
    west, north = _mm((columns - 1) * spacing / 2.0), _mm((rows - 1) * spacing / 2.0)
    offsets: list[Vector3] = []
    for k in range(agents):
        row, column = divmod(k, columns)
        in_row = min(columns, agents - row * columns)
        indent = _mm((columns - in_row) * spacing / 2.0)
        offsets.append((_mm(column * spacing + indent - west), _mm(north - row * spacing), 0.0))
    return offsets


def _relay_range(spacing: float) -> float:
    return _mm(RELAY_RANGE_FACTOR * spacing)


def _relay_neighbours(offsets: list[Vector3], ids: list[int],
                      delta: float) -> dict[int, list[int]]:
    graph: dict[int, list[int]] = {}
    for agent, own in zip(ids, offsets):
        distances = ((math.dist(own, other), other_id) for other_id, other in zip(ids, offsets))
        near = sorted((_mm(distance), other_id) for distance, other_id in distances
                      if other_id != agent and distance < delta)
        if near:
            graph[agent] = [other_id for _, other_id in near]
    return graph


def _legs(start: Vector3, plan: tuple[dict[str, Any], ...]) -> list[dict[str, Any]]:
    """``plan`` (:data:`PLANS`) from ``start``: each ``by`` turned into the absolute ``to``."""
    legs: list[dict[str, Any]] = []
    position = start
    for leg in plan:
        entry: dict[str, Any] = {'phase': str(leg['phase'])}
        if 'by' in leg:
            x, y, z = (_mm(p + d) for p, d in zip(position, leg['by']))
            position = (x, y, z)
            entry['to'] = list(position)
        entry.update((key, value) for key, value in leg.items() if key not in ('phase', 'by'))
        legs.append(entry)
    return legs


def _extent(offsets: list[Vector3], axis: int) -> float:
    """Width of the slots' bounding box along ``axis`` (0: x, 1: y) [m]."""
    values = [offset[axis] for offset in offsets]
    return max(values) - min(values)


def _mm(value: float) -> float:
    """``value`` rounded to the millimetre, without a negative zero."""
    return round(value, 3) + 0.0


def _count(value: object, what: str) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise FleetError(f'{what}: expected an integer >= 1, found {value!r}')
    return value


def _shape(value: object) -> FormationShape:
    for shape in FormationShape:
        if value == shape:
            return shape
    raise FleetError(f'shape: expected one of {", ".join(FormationShape)}, found {value!r}')


def _spacing(value: object) -> float:
    spacing = round(finite_number(value, 'spacing', FleetError), 3)
    if spacing < MIN_SEPARATION:
        raise FleetError(f'spacing: expected at least min_separation = {MIN_SEPARATION:g} m, '
                         f'found {value!r}')
    return spacing


def _name(value: object) -> str:
    if not isinstance(value, str) or not MISSION_NAME_PATTERN.fullmatch(value):
        raise FleetError(f'name: expected letters, digits, _ . - (not starting with . or -), '
                         f'found {value!r}')
    return value
