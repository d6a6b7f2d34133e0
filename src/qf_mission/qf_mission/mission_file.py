"""Mission files: YAML to the mission model, the structure checked by pydantic and
the meaning by qf.

A mission file (``docs/mission-format.md``) describes any number of formations
(paper, Sections 2 and 4; formation ids unique): for each formation its control
scheme, agent mass, the agents with their offsets from the formation's virtual
leader (VL), an optional relay graph, and the mission planner's legs (join,
track, sweep, hover, reshape) that drive the VL; and, optionally, the faults to
inject, a geofence and a disturbance.

Everything is checked before anything flies.  :func:`parse_mission` refuses a
mission with a :class:`~.model.MissionError` whose message starts with the
field path
(``formations[0].agents[2].offset: expected 3 finite numbers within +-1e+06 m,
found [1, 'a', 3]``) for:

* the file (:func:`load_mission`): not UTF-8, not YAML, a key repeated in a
  mapping, a list or mapping as a key, nesting deeper than :data:`MAX_NESTING`, a
  value its YAML tag cannot build (``!!int ''``, the date ``2001-13-45``, an
  integer of more than 4300 digits); these name ``(file)`` with the line and column;
* structure, by pydantic with the models of :mod:`~.mission_schema` (worded by
  :mod:`~.refusals`): unknown keys (the message lists the allowed ones), missing
  keys, wrong types, NaN/inf (and integers beyond the floats), non-positive
  durations, speeds, periods and masses, unknown phases, schemes, fault kinds and
  kill targets; ids beyond the messages' ``uint32``, coordinates, offsets and
  lengths beyond :data:`MAX_LENGTH`, a cut beyond :data:`MAX_MISSION_TIME`, a
  reshape leg longer than 600 s, a name longer than :data:`MAX_NAME_LENGTH`;
* identity: duplicate agent ids, an agent id used in two formations, duplicate
  formation ids, a relay graph naming agents outside the formation;
* legs and offsets: the first leg not a join, or a join later; two offsets of one
  formation closer than ``min_separation``; a leg faster than ``max_speed``; a
  sweep faster than the bandwidth bound ``min_sweep_period`` or ending off its
  line; a reshape that is no shape or offsets, or whose transition brings two slots
  too close; a ``plan.repeat`` whose repeated legs (those after the join) do not end
  at ``plan.start`` where they begin (the legs of every repetition are parsed and
  checked again, so the plan checks below see the plan flown out in full); a plan
  that reaches past :data:`MAX_MISSION_TIME` or that the checks would sample more
  than :data:`MAX_PLAN_SAMPLES` times;
* the plan as a whole, by :func:`~.checks.check_plan` once the formations are
  built: start positions, slots above the ground, slot separation between
  every pair of slots and altitude separation between every pair of formations
  whose footprints overlap;
* faults: unknown agents or formations, a fault after the mission's end, a restart
  without a stop, a kill of something already dead (killed or stopped, not yet
  restarted);
* the optional ``geofence``: exactly one of ``box`` or ``cylinder``, each [min, max]
  with min < max; :func:`~.checks.check_plan` then refuses slots and start positions
  outside it.

Frames and units: positions are in the ``world`` frame (ENU, z up) in metres,
times in seconds of mission time (t = 0 when the mission starts), yaw in
radians about world z, speeds in m/s, masses in kg.

This module does not import rclpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
import yaml
from pydantic import ConfigDict, TypeAdapter, ValidationError

from qf_core.vocabulary import FenceShape, KillTarget, Phase
from qf_mission import mission_schema as schema
from qf_mission.checks import check_plan
from qf_mission.disturbance import DisturbanceConfig, DisturbanceError
from qf_mission.geofence import Geofence, GeofenceError
from qf_mission.mission_schema import (
    INTERACTIVE_PLAN,
    MAX_ID,
    MAX_LENGTH,
    MAX_MISSION_TIME,
    MAX_NAME_LENGTH,
    MAX_RESHAPE_SAMPLES,
    RESHAPE_DT,
)
from qf_mission.model import (
    DEFAULT_LEADER_BLEND,
    DEFAULT_MAX_SPEED,
    DEFAULT_MIN_SWEEP_PERIOD,
    DEFAULT_SAMPLE_DT,
    MISSION_NAME_PATTERN,
    AgentSpec,
    Fault,
    FaultKind,
    FormationPlan,
    Leg,
    Mission,
    MissionError,
    Vector3,
)
from qf_mission.refusals import FieldError, refusal, show, type_name
from qf_mission.reshape import (
    ReshapeError,
    SlotTable,
    check_transition,
    requested_offsets,
)

__all__ = [
    'DEFAULT_LEADER_BLEND', 'DEFAULT_MAX_SPEED', 'DEFAULT_MIN_SWEEP_PERIOD',
    'DEFAULT_SAMPLE_DT', 'INTERACTIVE_PLAN', 'MAX_ID', 'MAX_LENGTH', 'MAX_MISSION_TIME',
    'MAX_NAME_LENGTH', 'MAX_NESTING', 'MAX_PLAN_SAMPLES', 'MAX_RESHAPE_SAMPLES',
    'MISSION_NAME_PATTERN', 'ground_point', 'load_mission', 'parse_live_fault',
    'parse_mission',
]

_HALF_PERIOD_TOLERANCE = 1e-6
"""How far from a whole number of half periods a sweep may end [half periods]."""
MAX_PLAN_SAMPLES = 100_000
"""Most times the plan checks sample (mission duration / ``mission.sample_dt``)."""
MAX_NESTING = 32
"""Deepest nesting of lists and mappings in a mission file (the format's is 8)."""


# --------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------

class _StrictLoader(yaml.SafeLoader):
    """Safe YAML loader that refuses duplicate and unhashable keys in a mapping and
    nesting deeper than :data:`MAX_NESTING`, and turns a value its constructor cannot
    build (``!!int ''``, the date ``2001-13-45``, an integer of more than 4300 digits)
    into a :class:`yaml.constructor.ConstructorError` at that value."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: yaml.Node | None, index: int) -> yaml.Node | None:
        self._depth += 1
        try:
            if self._depth > MAX_NESTING:
                raise yaml.composer.ComposerError(
                    None, None, f'expected lists and mappings nested at most {MAX_NESTING} '
                    f'deep, found deeper nesting', self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_object(self, node: yaml.Node, deep: bool = False) -> Any:
        try:
            return super().construct_object(node, deep=deep)
        except yaml.YAMLError:
            raise
        except (ArithmeticError, AttributeError, LookupError, TypeError, ValueError) as error:
            found = f' {show(node.value)}' if isinstance(node, yaml.ScalarNode) else ''
            raise yaml.constructor.ConstructorError(
                None, None, f'expected a value of {node.tag}, found{found} ({error})',
                node.start_mark) from None


def _construct_mapping_without_duplicates(loader: _StrictLoader, node: yaml.MappingNode,
                                          deep: bool = False) -> dict[Any, Any]:
    loader.flatten_mapping(node)
    seen: dict[Any, Any] = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            duplicate = key in seen
        except TypeError:  # a list or a mapping
            raise yaml.constructor.ConstructorError(
                'while constructing a mapping', node.start_mark,
                f'expected a key that is a number or a word, found a '
                f'{"list" if isinstance(key_node, yaml.SequenceNode) else "mapping"}',
                key_node.start_mark) from None
        if duplicate:
            raise yaml.constructor.ConstructorError(
                'while constructing a mapping', node.start_mark,
                f'found duplicate key {show(key)}', key_node.start_mark)
        seen[key] = loader.construct_object(value_node, deep=deep)
    return seen


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                              _construct_mapping_without_duplicates)


def load_mission(path: str | Path) -> Mission:
    """Read and validate a mission file.

    :param path: the YAML mission file.
    :return: the validated mission, with ``source`` set to ``str(path)``.
    :raises MissionError: the file cannot be read, is not YAML (or repeats a key in
        a mapping), is not a mapping, or fails any check of :func:`parse_mission`.
    """
    source = str(path)
    try:
        text = Path(path).read_text(encoding='utf-8')
    except (OSError, UnicodeDecodeError) as error:
        raise MissionError(source, '(file)', f'cannot read the mission file: {error}') from error
    try:
        data = yaml.load(text, Loader=_StrictLoader)
    except yaml.YAMLError as error:
        raise MissionError(source, '(file)', f'expected a YAML document, found a YAML error '
                                             f'{_describe_yaml_error(error, text)}') from error
    return parse_mission(data, source=source)


def _describe_yaml_error(error: yaml.YAMLError, text: str) -> str:
    """``at line L, column C: problem (context)`` for a PyYAML error in ``text``."""
    if isinstance(error, yaml.MarkedYAMLError):
        mark = error.problem_mark or error.context_mark
        where = f'at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        problem = error.problem or 'invalid YAML'
        context = f' ({error.context})' if error.context else ''
        return f'{where}: {problem}{context}'
    if isinstance(error, yaml.reader.ReaderError) and isinstance(error.position, int):
        line = text.count('\n', 0, error.position) + 1
        column = error.position - (text.rfind('\n', 0, error.position) + 1) + 1
        return (f'at line {line}, column {column}: unacceptable character '
                f'#x{error.character:04x} (not printable)'
                if isinstance(error.character, int) else f'at line {line}, column {column}')
    return ': ' + ' '.join(str(error).split())


def _fail(path: str, detail: str) -> NoReturn:
    raise FieldError(path, detail)


def parse_mission(data: Any, source: str = '<mission>') -> Mission:
    """Validate a mission given as the mapping a YAML file decodes to.

    :param data: the decoded document (normally a dict with ``mission``,
        ``formations`` and optionally ``faults``, ``geofence``, ``disturbance``).
    :param source: file name or label used in error messages and kept in
        :attr:`Mission.source`.
    :return: the validated, resolved mission.
    :raises MissionError: on the first problem found; the message names the field
        path, what was expected and what was found.
    """
    try:
        try:
            document = schema.MissionFile.model_validate(data)
        except ValidationError as error:
            raise refusal(error, data, schema.MissionFile, '') from None
        return _mission(document, source)
    except FieldError as error:
        raise MissionError(source, error.path, error.detail) from None


# --------------------------------------------------------------------------
# The mission, built from the checked structure
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class _Limits:
    min_separation: float
    max_speed: float
    min_sweep_period: float


def _vector(value: list[float]) -> Vector3:
    return (value[0], value[1], value[2])


def _mission(document: schema.MissionFile, source: str) -> Mission:
    header = document.mission
    limits = _Limits(header.min_separation, header.max_speed, header.min_sweep_period)
    formations: list[FormationPlan] = []
    formation_paths: dict[int, str] = {}
    agent_paths: dict[int, str] = {}
    for index, entry in enumerate(document.formations):
        path = f'formations[{index}]'
        formation = _formation(entry, path, limits, agent_paths)
        if formation.id in formation_paths:
            _fail(f'{path}.id', f'formation {formation.id} is already defined by '
                                f'{formation_paths[formation.id]}')
        formation_paths[formation.id] = path
        formations.append(formation)

    mission = Mission(
        name=header.name,
        min_separation=header.min_separation,
        min_altitude_separation=header.min_altitude_separation,
        footprint_margin=header.footprint_margin,
        max_speed=header.max_speed,
        min_sweep_period=header.min_sweep_period,
        sample_dt=header.sample_dt,
        formations=tuple(formations),
        faults=(),
        source=source,
        geofence=None if document.geofence is None else _geofence(document.geofence),
        disturbance=(None if document.disturbance is None
                     else _disturbance(document.disturbance)),
    )
    _check_plan_samples(mission)
    check_plan(mission)
    return replace(mission, faults=_faults(document.faults or [], mission))


def _check_plan_samples(mission: Mission) -> None:
    """The plan checks sample at most :data:`MAX_PLAN_SAMPLES` times (the planned
    formations: an interactive one has no plan to sample)."""
    mission = mission.planned()
    if not mission.formations:
        return
    samples = mission.duration / mission.sample_dt
    if samples > MAX_PLAN_SAMPLES:
        longest = max(range(len(mission.formations)),
                      key=lambda i: mission.formations[i].duration)
        path = ('mission.sample_dt' if mission.duration / DEFAULT_SAMPLE_DT <= MAX_PLAN_SAMPLES
                else f'formations[{longest}].plan')
        _fail(path, f'expected a plan the checks sample at most {MAX_PLAN_SAMPLES} times '
                    f'(duration / mission.sample_dt), found {mission.duration:.6g} s / '
                    f'{mission.sample_dt:g} s = {samples:.3g}; shorten the plan or raise '
                    f'mission.sample_dt')


def _disturbance(entry: schema.Disturbance) -> DisturbanceConfig:
    try:
        return DisturbanceConfig(
            wind=_vector(entry.wind), gust_intensity=entry.gust_intensity,
            turbulence_altitude=entry.turbulence_altitude,
            drag_coefficient=entry.drag_coefficient,
            noise_position=entry.odometry_noise.position,
            noise_velocity=entry.odometry_noise.velocity, seed=entry.seed)
    except DisturbanceError as error:
        _fail('disturbance', str(error))


def _geofence(entry: schema.Geofence) -> Geofence:
    """``geofence: {box: {x: [min, max], y: [min, max]} | cylinder: {centre, radius},
    ceiling}``: exactly one shape, each interval min < max."""
    path = 'geofence'
    shapes = [shape for shape in (FenceShape.BOX, FenceShape.CYLINDER)
              if getattr(entry, shape) is not None]
    if len(shapes) != 1:
        _fail(path, f'expected exactly one of box, cylinder, found '
                    f'{", ".join(shapes) or "none"}')
    bounds: tuple[float, ...]
    if entry.box is not None:
        for axis in ('x', 'y'):
            low, high = getattr(entry.box, axis)
            if not low < high:
                _fail(f'{path}.box.{axis}', f'expected [min, max], two finite numbers '
                                            f'within +-{MAX_LENGTH:g} m with min < max, '
                                            f'found {show([low, high])}')
        bounds = (*entry.box.x, *entry.box.y)
    else:
        assert entry.cylinder is not None
        bounds = (*entry.cylinder.centre, entry.cylinder.radius)
    try:
        return Geofence(shapes[0], bounds, entry.ceiling)
    except GeofenceError as error:
        _fail(path, str(error))


def _formation(entry: schema.Formation, path: str, limits: _Limits,
               agent_paths: dict[int, str]) -> FormationPlan:
    agents: list[AgentSpec] = []
    for index, agent in enumerate(entry.agents):
        agent_path = f'{path}.agents[{index}]'
        if agent.id in agent_paths:
            _fail(f'{agent_path}.id', f'quadcopter {agent.id} is already used by '
                                      f'{agent_paths[agent.id]}; numbers are global')
        agent_paths[agent.id] = agent_path
        offset = _vector(agent.offset)
        for other_index, other in enumerate(agents):
            gap = math.dist(offset, other.offset)
            if gap < limits.min_separation:
                _fail(f'{agent_path}.offset',
                      f'expected at least mission.min_separation = {limits.min_separation:g} m '
                      f'from every other offset of the formation, found {gap:.3g} m from '
                      f'quadcopter {other.id} ({path}.agents[{other_index}].offset = '
                      f'{list(other.offset)})')
        agents.append(AgentSpec(agent.id, offset, _vector(agent.initial_position)))

    relay_graph = _relay_graph(entry.relay_graph or {}, f'{path}.relay_graph',
                               tuple(agent.id for agent in agents), entry.id)
    if 'leader_blend' in entry.model_fields_set and not entry.feedforward:
        _fail(f'{path}.leader_blend', 'expected only with feedforward: true (the paper\'s law '
                                      'flies its track legs at constant speed)')
    blend = entry.leader_blend if entry.feedforward else 0.0
    if isinstance(entry.plan, str):  # plan: interactive
        return FormationPlan(entry.id, entry.scheme, entry.mass, tuple(agents), relay_graph,
                             ground_point(agents), 0.0, (), entry.feedforward, blend,
                             interactive=True)
    legs = _plan(entry.plan, f'{path}.plan', limits, agents, blend)
    return FormationPlan(entry.id, entry.scheme, entry.mass, tuple(agents), relay_graph,
                         _vector(entry.plan.start), entry.plan.yaw, legs, entry.feedforward,
                         blend)


def ground_point(agents: Sequence[AgentSpec]) -> Vector3:
    """Where an interactive formation's virtual leader is on the ground [m; world]: the
    mean over its agents of ``initial_position - offset`` in x and y, at z = 0 (the point
    whose slots are nearest, in the mean, to where the quadcopters stand)."""
    xy = np.mean([np.subtract(a.initial_position, a.offset)[:2] for a in agents], axis=0)
    return (float(xy[0]), float(xy[1]), 0.0)


def _relay_graph(raw: dict[int, list[int]], path: str, agent_ids: tuple[int, ...],
                 formation_id: int) -> tuple[tuple[int, tuple[int, ...]], ...]:
    members = f'the agents of formation {formation_id}: {", ".join(map(str, agent_ids))}'
    graph: list[tuple[int, tuple[int, ...]]] = []
    for key, value in raw.items():
        key_path = f'{path}[{show(key)}]'
        if key not in agent_ids:
            _fail(key_path, f'expected a key among {members}; found {show(key)}')
        neighbours: list[int] = []
        for index, neighbour in enumerate(value):
            neighbour_path = f'{key_path}[{index}]'
            if neighbour not in agent_ids:
                _fail(neighbour_path, f'expected a neighbour among {members}; found '
                                      f'{show(neighbour)}')
            if neighbour == key:
                _fail(neighbour_path, f'quadcopter {key} cannot relay to itself')
            if neighbour in neighbours:
                _fail(neighbour_path, f'neighbour {neighbour} is listed twice')
            neighbours.append(neighbour)
        graph.append((key, tuple(neighbours)))
    return tuple(sorted(graph))


def _plan(plan: schema.Plan, path: str, limits: _Limits, agents: Sequence[AgentSpec],
          blend: float) -> tuple[Leg, ...]:
    """The plan's legs, chained from ``plan.start``; ``blend`` is the formation's
    ``leader_blend`` [s] (0: constant-speed track legs).

    With ``repeat: N`` the legs after the join are flown N times, the legs of every
    repetition parsed and checked again from where the previous one ended (its
    position, time and offsets), so the result is the plan written out in full and
    every check of the loader and of :func:`~.checks.check_plan` sees every
    repetition.  The repeated legs must end at ``start``, where they begin: a
    repetition is the same flight again, never one that drifts.
    """
    start = _vector(plan.start)
    offsets = [agent.offset for agent in agents]  # as reshape legs leave them
    ids = [agent.id for agent in agents]
    legs: list[Leg] = []

    def fly(indices: range, repetition: str) -> None:
        position, time = (legs[-1].end, legs[-1].end_time) if legs else (start, 0.0)
        for index in indices:
            leg_path = f'{path}.legs[{index}]'
            try:
                leg = _leg(plan.legs[index], leg_path, index, position, time, limits,
                           offsets, ids, blend)
            except FieldError as error:
                raise FieldError(error.path, repetition + error.detail) from None
            if not leg.end_time <= MAX_MISSION_TIME:
                _fail(leg_path, f'{repetition}expected the plan to end by t = '
                                f'{MAX_MISSION_TIME:g} s, found this {leg.phase} leg ending at '
                                f't = {leg.end_time:.6g} s')
            legs.append(leg)
            position, time = leg.end, leg.end_time

    fly(range(len(plan.legs)), '')
    if plan.repeat > 1:
        _check_repeatable(legs, start, plan.repeat, f'{path}.repeat')
        for k in range(2, plan.repeat + 1):
            fly(range(1, len(plan.legs)), f'in repetition {k} of {plan.repeat} (plan.repeat): ')
    return tuple(legs)


def _check_repeatable(legs: Sequence[Leg], start: Vector3, repeat: int, path: str) -> None:
    """The legs after the join, parsed once, can be flown ``repeat`` times: they exist,
    end at ``start`` where they begin, and ``repeat`` of them keep the plan within
    :data:`MAX_MISSION_TIME` and :data:`MAX_PLAN_SAMPLES` legs (each leg is a boundary
    the plan checks sample)."""
    loop = legs[1:]
    if not loop:
        _fail(path, 'expected legs after the join to repeat, found only the join')
    if loop[-1].end != start:
        _fail(path, f'expected the repeated legs (legs[1] to legs[{len(loop)}]) to end at '
                    f'plan.start {list(start)}, where they begin, so that every repetition '
                    f'starts where the previous one ended; found them ending at '
                    f'{list(loop[-1].end)}; add a leg back to plan.start')
    period = loop[-1].end_time - loop[0].start_time  # [s] of one repetition
    if repeat * len(loop) > MAX_PLAN_SAMPLES:
        _fail(path, f'expected at most {MAX_PLAN_SAMPLES} legs in the repeated plan, found '
                    f'{repeat} x {len(loop)} legs')
    if repeat > (MAX_MISSION_TIME - loop[0].start_time) / period:
        _fail(path, f'expected the plan to end by t = {MAX_MISSION_TIME:g} s, found '
                    f'{loop[0].start_time:.6g} s of join + {repeat} x {period:.6g} s of '
                    f'repeated legs')


def _reshape(entry: schema.ReshapeLeg, path: str, time: float, position: Vector3,
             offsets: list[Vector3], limits: _Limits, ids: Sequence[int]) -> Leg:
    """A reshape leg: the VL holds while the slots fly from ``offsets`` into the new shape.

    ``offsets`` (the formation's offsets before the leg, of the agents ``ids``)
    become those after it.
    """
    if (entry.shape is None) == (entry.offsets is None):
        _fail(path, 'expected exactly one of shape (with spacing) or offsets (one per agent)')
    if entry.shape is not None and entry.spacing is None:
        _fail(f'{path}.spacing', f'missing; a {entry.shape} needs a spacing [m]')
    explicit = [_vector(offset) for offset in entry.offsets or []]
    try:
        target, name = requested_offsets(entry.shape or '', explicit, entry.spacing or 0.0,
                                         ids, np.array(offsets, dtype=float))
    except ReshapeError as error:
        _fail(path, str(error))
    table = SlotTable.fixed(ids, np.array(offsets, dtype=float),
                            name).reshaped(target, name, 0.0, entry.duration)
    check = check_transition(table, lambda tau: np.asarray(position, dtype=float),
                             min_separation=limits.min_separation, dt=RESHAPE_DT)
    if not check.accepted:
        _fail(path, f'expected a transition that keeps the separations, found '
                    f'{check.reason}')
    after = [(float(x), float(y), float(z)) for x, y, z in target]
    offsets[:] = after
    return Leg(Phase.RESHAPE, time, entry.duration, position, position, shape=name,
               offsets=tuple(after))


def _leg(entry: schema.LegEntry, path: str, index: int, position: Vector3, time: float,
         limits: _Limits, offsets: list[Vector3], ids: Sequence[int], blend: float) -> Leg:
    if index == 0 and entry.phase != Phase.JOIN:
        _fail(f'{path}.phase', f'expected the first leg to be join (the VL holds at '
                               f'plan.start while the agents take off and form up), '
                               f'found {entry.phase}')
    if index > 0 and entry.phase == Phase.JOIN:
        _fail(f'{path}.phase', 'expected join only as the first leg; use hover to hold '
                               'later in the plan')
    if isinstance(entry, (schema.JoinLeg, schema.HoverLeg)):
        return Leg(entry.phase, time, entry.duration, position, position)
    if isinstance(entry, schema.ReshapeLeg):
        return _reshape(entry, path, time, position, offsets, limits, ids)

    end, speed = _vector(entry.to), entry.speed
    length = math.dist(position, end)
    if length == 0.0:
        _fail(f'{path}.to', f'expected a point other than the leg start {list(position)} '
                            f'(the end of the previous leg); use hover to hold a point')
    duration = length / speed
    if not 0.0 < duration <= MAX_MISSION_TIME:
        _fail(f'{path}.speed', f'expected a leg of a duration |to - start| / speed in (0, '
                               f'{MAX_MISSION_TIME:g}] s, found {length:.6g} m / {speed:g} m/s '
                               f'= {duration:.6g} s')

    if isinstance(entry, schema.TrackLeg):
        if speed > limits.max_speed:
            _fail(f'{path}.speed', f'expected at most mission.max_speed = '
                                   f'{limits.max_speed:g} m/s, found {speed:g} m/s')
        if blend == 0.0:
            return Leg(entry.phase, time, duration, position, end, speed)
        leg = Leg(entry.phase, time, duration, position, end, speed,
                  blend=min(blend, 0.5 * duration))
        if leg.peak_speed > limits.max_speed:
            _fail(f'{path}.speed', f'expected a peak VL speed |to - start| / (duration - '
                                   f'blend) of at most mission.max_speed = '
                                   f'{limits.max_speed:g} m/s, found {length:.6g} m / '
                                   f'({duration:.6g} s - {leg.blend:.6g} s) = '
                                   f'{leg.peak_speed:.3g} m/s (the speed ramps of '
                                   f'leader_blend at both ends of a feed-forward track leg '
                                   f'raise the peak above the mean speed {speed:g} m/s); '
                                   f'lower the speed or leader_blend')
        return leg

    amplitude, period = entry.amplitude, entry.period
    if math.hypot(end[0] - position[0], end[1] - position[1]) == 0.0:
        _fail(f'{path}.to', f'expected a horizontal displacement from the leg start '
                            f'{list(position)} (the sweep is across the leg direction in '
                            f'the X-Y plane), found a vertical leg to {list(end)}')
    if period < limits.min_sweep_period:
        _fail(f'{path}.period', f'expected at least mission.min_sweep_period = '
                                f'{limits.min_sweep_period:g} s (the sweep must stay within '
                                f'the closed-loop bandwidth), found {period:g} s')
    half_periods = 2.0 * duration / period
    if not math.isfinite(half_periods):
        _fail(f'{path}.period', f'expected a period that divides the sweep of {duration:.6g} s '
                                f'into a finite number of half periods, found {period:g} s')
    whole = round(half_periods)
    if whole < 1 or abs(half_periods - whole) > _HALF_PERIOD_TOLERANCE:
        suggestions = sorted({max(1, math.floor(half_periods)), max(1, math.ceil(half_periods))})
        options = ' or '.join(f'{2.0 * duration / n:.6g} s' for n in suggestions)
        _fail(f'{path}.period', f'expected the sweep to last a whole number of half periods '
                                f'so that it ends on its line at `to`; it lasts '
                                f'{duration:.6g} s (|to - start| / speed) = {half_periods:.6g} '
                                f'half periods of {period:g} s; try period {options}')
    leg = Leg(entry.phase, time, duration, position, end, speed, amplitude, period)
    if leg.peak_speed > limits.max_speed:
        _fail(f'{path}.speed', f'expected a peak VL speed sqrt(speed^2 + '
                               f'(2 pi amplitude / period)^2) of at most mission.max_speed = '
                               f'{limits.max_speed:g} m/s, found {leg.peak_speed:.3g} m/s')
    return leg


# --------------------------------------------------------------------------
# Faults
# --------------------------------------------------------------------------

_FaultEntry = (schema.CutUplink | schema.CutRelay | schema.StopStation | schema.RestartStation
               | schema.KillAgent | schema.KillPlant | schema.KillStation | schema.KillRecorder)
_FAULT: TypeAdapter[_FaultEntry] = TypeAdapter(schema.FaultEntry,
                                               config=ConfigDict(defer_build=True))


def _faults(entries: Sequence[_FaultEntry], mission: Mission) -> tuple[Fault, ...]:
    """The faults sorted by time, each against the mission, then in their order: a
    restart needs a stop before it, and nothing dead is killed or stopped again."""
    agents = {agent_id for formation in mission.formations for agent_id in formation.agent_ids}
    formation_ids = set(mission.formation_ids)
    faults = sorted(((f'faults[{index}]', _fault(entry, f'faults[{index}]', mission, agents,
                                                 formation_ids))
                     for index, entry in enumerate(entries)), key=lambda item: item[1].at)
    stopped: set[int] = set()
    dead_until: dict[tuple[str, int], float] = {}  # killed target -> when it restarts [s]
    for path, fault in faults:
        if fault.kind == FaultKind.KILL:
            assert fault.target is not None
            key = (fault.target, fault.formation or fault.agent or 0)
            if dead_until.get(key, -math.inf) > fault.at:
                _fail(path, f'the {_kill_label(fault)} killed earlier is still dead at '
                            f't = {fault.at:g} s (restarted at t = {dead_until[key]:g} s); '
                            f'kill it after its restart')
            if fault.target == KillTarget.STATION and fault.formation in stopped:
                _fail(path, f'station of formation {fault.formation} is stopped at '
                            f't = {fault.at:g} s (stop_station); restart it first')
            dead_until[key] = fault.until
        elif fault.kind == FaultKind.STOP_STATION:
            assert fault.formation is not None
            if dead_until.get((KillTarget.STATION, fault.formation), -math.inf) > fault.at:
                _fail(path, f'station of formation {fault.formation} is killed at '
                            f't = {fault.at:g} s; stop it after its restart')
            if fault.formation in stopped:
                _fail(path, f'station of formation {fault.formation} is already stopped at '
                            f't = {fault.at:g} s; restart it first')
            stopped.add(fault.formation)
        elif fault.kind == FaultKind.RESTART_STATION:
            assert fault.formation is not None
            if fault.formation not in stopped:
                _fail(path, f'expected an earlier stop_station of formation {fault.formation} '
                            f'before restarting it at t = {fault.at:g} s, found none')
            stopped.discard(fault.formation)
    return tuple(fault for _, fault in faults)


def _fault(entry: _FaultEntry, path: str, mission: Mission, agents: set[int],
           formation_ids: set[int]) -> Fault:
    """One fault: its time within the mission, its quadcopters and formation in it."""
    def agent(key: str, value: int) -> int:
        if value not in agents:
            _fail(f'{path}.{key}', f'expected a quadcopter of the mission '
                                   f'({", ".join(map(str, sorted(agents)))}), found {value}')
        return value

    def formation(value: int) -> int:
        if value not in formation_ids:
            _fail(f'{path}.formation', f'expected a formation of the mission '
                                       f'({", ".join(map(str, sorted(formation_ids)))}), '
                                       f'found {value}')
        return value

    at = entry.at
    if at > mission.duration:
        _fail(f'{path}.at', f'expected a mission time within the mission (0 to '
                            f'{mission.duration:.6g} s), found {at:g} s')
    if isinstance(entry, schema.CutUplink):
        return Fault(at, entry.kind, agent=agent('agent', entry.agent), duration=entry.duration)
    if isinstance(entry, schema.CutRelay):
        source, target = agent('from', entry.from_), agent('to', entry.to)
        if source == target:
            _fail(f'{path}.to', f'expected a quadcopter other than from = {source}')
        return Fault(at, entry.kind, from_agent=source, to_agent=target,
                     duration=entry.duration)
    if isinstance(entry, (schema.StopStation, schema.RestartStation)):
        return Fault(at, entry.kind, formation=formation(entry.formation))
    restart_after = entry.restart_after
    if restart_after is not None and at + restart_after > mission.duration:
        _fail(f'{path}.restart_after', f'expected a restart within the mission (at + '
                                       f'restart_after <= {mission.duration:.6g} s), found '
                                       f'{at:g} + {restart_after:g} s')
    return Fault(at, FaultKind.KILL, target=str(entry.target), restart_after=restart_after,
                 agent=(agent('agent', entry.agent)
                        if isinstance(entry, (schema.KillAgent, schema.KillPlant)) else None),
                 formation=(formation(entry.formation)
                            if isinstance(entry, schema.KillStation) else None))


def _kill_label(fault: Fault) -> str:
    if fault.target == KillTarget.RECORDER:
        return 'recorder'
    if fault.target == KillTarget.STATION:
        return f'station of formation {fault.formation}'
    return f'{fault.target} of quadcopter {fault.agent}'


def parse_live_fault(raw: Any, mission: Mission) -> Fault:
    """One fault asked for during a run (``tools/qf_fault.py``), checked as a mission's.

    :param raw: a fault mapping as in ``faults:`` without ``at`` (it applies now).
    :param mission: the mission flown.
    :return: the fault, with ``at`` = 0 (the caller sets the time it applies).
    :raises MissionError: as :func:`parse_mission` would, the path starting ``fault``.
    """
    if not isinstance(raw, dict):
        raise MissionError('live fault', 'fault', f'expected a mapping, found {type_name(raw)}')
    if 'at' in raw:
        raise MissionError('live fault', 'fault.at', 'a live fault applies now: give no at')
    data = {**raw, 'at': 0}
    agents = {agent_id for formation in mission.formations for agent_id in formation.agent_ids}
    try:
        try:
            entry = _FAULT.validate_python(data)
        except ValidationError as error:
            raise refusal(error, data, schema.FaultEntry, 'fault') from None
        return _fault(entry, 'fault', mission, agents, set(mission.formation_ids))
    except FieldError as error:
        raise MissionError('live fault', error.path, error.detail) from None

