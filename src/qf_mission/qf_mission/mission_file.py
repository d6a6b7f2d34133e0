"""Mission files: YAML to the mission model, with strict field-by-field validation.

A mission file (``docs/mission-format.md``) describes any number of formations
(paper, Sections 2 and 4; formation ids unique): for each formation its control
scheme, agent mass, the agents with their offsets from the formation's virtual
leader (VL), an optional relay graph, and the mission planner's legs (join,
track, sweep, hover) that drive the VL; and, optionally, the faults to inject.

Everything is checked before anything flies.  :func:`parse_mission` refuses a
mission with a :class:`~.model.MissionError` whose message starts with the
field path
(``formations[0].agents[2].offset: expected 3 finite numbers, found [1, 'a', 3]``)
for:

* the file: not UTF-8, not YAML, a key repeated in a mapping, a list or mapping
  as a key, nesting deeper than :data:`MAX_NESTING`, a value its YAML tag cannot
  build (``!!int ''``, the date ``2001-13-45``, an integer of more than 4300
  digits); these name ``(file)`` with the line and column;
* structure: unknown keys (the message lists the allowed ones), missing keys,
  wrong types, NaN/inf (and integers beyond the floats), non-positive durations,
  speeds, periods and masses, unknown phases, schemes and fault kinds;
* bounds: ids beyond the messages' ``uint32`` (:data:`MAX_ID`), coordinates,
  offsets and lengths beyond :data:`MAX_LENGTH`, a plan or a cut that reaches past
  :data:`MAX_MISSION_TIME`, a plan the checks would sample more than
  :data:`MAX_PLAN_SAMPLES` times, a reshape leg longer than 600 s
  (:data:`MAX_RESHAPE_SAMPLES`), a name longer than :data:`MAX_NAME_LENGTH`;
* identity: duplicate agent ids, an agent id used in two formations, duplicate
  formation ids, a relay graph naming agents outside the formation;
* legs and offsets: two offsets of one formation closer than
  ``min_separation``; a leg faster than ``max_speed``; a sweep faster than the
  bandwidth bound ``min_sweep_period`` or ending off its line; a ``plan.repeat``
  that is no integer >= 1, or whose repeated legs (those after the join) do not end
  at ``plan.start`` where they begin (the legs of every repetition are parsed and
  checked again, so the plan checks below see the plan flown out in full);
* the plan as a whole, by :func:`~.checks.check_plan` once the formations are
  built: start positions, slots above the ground, slot separation between
  every pair of slots and altitude separation between every pair of formations
  whose footprints overlap;
* faults: unknown agents or formations, a restart without a stop, a kill of
  something already dead (killed or stopped, not yet restarted);
* the optional ``geofence``: exactly one of ``box`` (``x``, ``y``: [min, max]) or
  ``cylinder`` (``centre`` [x, y], ``radius``), and a ``ceiling`` above the ground;
  :func:`~.checks.check_plan` then refuses slots and start positions outside it.

Frames and units: positions are in the ``world`` frame (ENU, z up) in metres,
times in seconds of mission time (t = 0 when the mission starts), yaw in
radians about world z, speeds in m/s, masses in kg.

This module does not import rclpy.
"""

from __future__ import annotations

import math
import re
import reprlib
import sys
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, NoReturn, TypeVar

import numpy as np
import yaml

from qf_core.checks import is_finite_number
from qf_core.vocabulary import (
    FLIGHT_PHASES,
    FenceShape,
    KillTarget,
    Phase,
    Scheme,
    SlotShape,
)
from qf_mission.checks import check_plan
from qf_mission.disturbance import DisturbanceConfig, DisturbanceError
from qf_mission.geofence import Geofence, GeofenceError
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
from qf_mission.reshape import (
    NAMED_SHAPES,
    ReshapeError,
    SlotTable,
    check_transition,
    requested_offsets,
)

_HALF_PERIOD_TOLERANCE = 1e-6
"""How far from a whole number of half periods a sweep may end [half periods]."""
MAX_ID = 2**32 - 1
"""The largest quadcopter or formation number: the messages carry them as ``uint32``."""
MAX_LENGTH = 1e6
"""[m] bound on every position coordinate, offset and length of a mission (1000 km):
beyond it a file describes no formation flight, and the plan checks' squared
distances would leave the floats."""
MAX_MISSION_TIME = 86_400.0
"""[s] the latest mission time a plan or a cut may reach (a day): mission times
become timers and ROS times (int64 nanoseconds) on the nodes."""
MAX_PLAN_SAMPLES = 100_000
"""Most times the plan checks sample (mission duration / ``mission.sample_dt``)."""
MAX_RESHAPE_SAMPLES = 12_000
"""Most times the check of one reshape leg samples (its duration / 0.05 s: 600 s)."""
MAX_NAME_LENGTH = 128
"""Most characters of ``mission.name`` (it is part of the bag folder's name)."""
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
            found = f' {_show(node.value)}' if isinstance(node, yaml.ScalarNode) else ''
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
                f'found duplicate key {_show(key)}', key_node.start_mark)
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


class _FieldError(Exception):
    """Internal: a field failed validation (path and detail, no source yet)."""

    def __init__(self, path: str, detail: str) -> None:
        super().__init__(path, detail)
        self.path = path
        self.detail = detail


def _fail(path: str, detail: str) -> NoReturn:
    raise _FieldError(path, detail)


def parse_mission(data: Any, source: str = '<mission>') -> Mission:
    """Validate a mission given as the mapping a YAML file decodes to.

    :param data: the decoded document (normally a dict with ``mission``,
        ``formations`` and optionally ``faults``).
    :param source: file name or label used in error messages and kept in
        :attr:`Mission.source`.
    :return: the validated, resolved mission.
    :raises MissionError: on the first problem found; the message names the field
        path, what was expected and what was found.
    """
    try:
        return _parse(data, source)
    except _FieldError as error:
        raise MissionError(source, error.path, error.detail) from None


# --------------------------------------------------------------------------
# Field helpers
# --------------------------------------------------------------------------

class _ShortRepr(reprlib.Repr):
    """``repr`` bounded in work and length: a few levels and entries of a structure
    (YAML aliases may share and nest one list without end), dicts in their order, and
    an integer beyond ~4300 digits (which ``repr`` refuses) by its size."""

    def __init__(self) -> None:
        super().__init__()
        self.maxlevel, self.maxlist, self.maxdict = 3, 8, 8
        self.maxstring, self.maxlong, self.maxother = 80, 80, 80

    def repr_int(self, x: int, level: int) -> str:
        if x.bit_length() > 1000:
            return f'<an integer of {x.bit_length()} bits>'
        return super().repr_int(x, level)

    def repr_dict(self, x: dict[Any, Any], level: int) -> str:
        if not x:
            return '{}'
        if level <= 0:
            return '{...}'
        pieces = [f'{self.repr1(key, level - 1)}: {self.repr1(value, level - 1)}'
                  for key, value in list(x.items())[:self.maxdict]]
        return '{' + ', '.join(pieces + ['...'] * (len(x) > self.maxdict)) + '}'


_SHORT_REPR = _ShortRepr()


def _show(value: Any) -> str:
    """Short repr of a found value for error messages."""
    text = _SHORT_REPR.repr(value)
    return text if len(text) <= 80 else text[:77] + '...'


def _finite(value: Any) -> bool:
    """:func:`is_finite_number`, False (not OverflowError) for an int beyond the floats."""
    if isinstance(value, int) and not -sys.float_info.max <= value <= sys.float_info.max:
        return False
    return is_finite_number(value)


def _type_name(value: Any) -> str:
    return 'null' if value is None else type(value).__name__


def _mapping(value: Any, path: str, what: str, required: Sequence[str],
             optional: Sequence[str] = ()) -> dict[str, Any]:
    """Check ``value`` is a mapping with exactly the allowed string keys."""
    allowed = list(required) + list(optional)
    if not isinstance(value, dict):
        _fail(path, f'expected {what} (a mapping with keys {", ".join(allowed)}), '
                    f'found {_type_name(value)} {_show(value)}')
    for key in value:
        if key not in allowed:
            _fail(_join(path, key), f'unknown key {key!r} in {what}; allowed keys: '
                                    f'{", ".join(allowed)}')
    for key in required:
        if key not in value:
            _fail(_join(path, key), f'missing; {what} requires keys {", ".join(required)}'
                  + (f' (optional: {", ".join(optional)})' if optional else ''))
    return value


def _join(path: str, key: Any) -> str:
    if path == _ROOT:
        path = ''
    if isinstance(key, str) and re.fullmatch(r'[A-Za-z_][A-Za-z0-9_]*', key):
        return f'{path}.{key}' if path else key
    return f'{path}[{_show(key)}]' if path else _show(key)


def _number(value: Any, path: str, *, positive: bool = False,
            nonnegative: bool = False, at_most: float = math.inf, unit: str = '') -> float:
    """A finite real number (not bool), optionally > 0 or >= 0, and <= ``at_most``."""
    bound = ' > 0' if positive else ' >= 0' if nonnegative else ''
    if not _finite(value):
        _fail(path, f'expected a finite number{bound}, found {_type_name(value)} {_show(value)}')
    number = float(value)
    if positive and number <= 0.0:
        _fail(path, f'expected a finite number > 0, found {_show(value)}')
    if nonnegative and number < 0.0:
        _fail(path, f'expected a finite number >= 0, found {_show(value)}')
    if number > at_most:
        _fail(path, f'expected at most {at_most:g}{unit}, found {_show(value)}')
    return number


def _length(value: Any, path: str, *, positive: bool = False,
            nonnegative: bool = False) -> float:
    """A length [m] of at most :data:`MAX_LENGTH`."""
    return _number(value, path, positive=positive, nonnegative=nonnegative,
                   at_most=MAX_LENGTH, unit=' m')


def _vector3(value: Any, path: str) -> Vector3:
    """Exactly three finite numbers."""
    if (not isinstance(value, (list, tuple)) or len(value) != 3
            or not all(_finite(v) for v in value)):
        _fail(path, f'expected 3 finite numbers, found {_show(value)}')
    return (float(value[0]), float(value[1]), float(value[2]))


def _position(value: Any, path: str) -> Vector3:
    """A position or offset [m; world]: three finite numbers within +-:data:`MAX_LENGTH`."""
    vector = _vector3(value, path)
    if max(abs(v) for v in vector) > MAX_LENGTH:
        _fail(path, f'expected 3 finite numbers within +-{MAX_LENGTH:g} m, found '
                    f'{_show(value)}')
    return vector


def _identifier(value: Any, path: str, what: str) -> int:
    """A positive integer id (not bool) that fits the messages' uint32."""
    if (not isinstance(value, int) or isinstance(value, bool)
            or not 1 <= value <= MAX_ID):
        _fail(path, f'expected {what} (an integer >= 1 and <= {MAX_ID}, the messages\' '
                    f'uint32), found {_type_name(value)} {_show(value)}')
    return int(value)


_Word = TypeVar('_Word', Phase, Scheme, FaultKind, KillTarget, SlotShape)


def _choice(value: Any, path: str, choices: Sequence[_Word], what: str) -> _Word:
    """The member of ``choices`` (StrEnum words) that ``value`` spells."""
    if isinstance(value, str):
        for choice in choices:
            if value == choice:
                return choice
    _fail(path, f'expected {what}: one of {", ".join(choices)}; found {_show(value)}')


def _list(value: Any, path: str, what: str, *, nonempty: bool = True) -> list[Any]:
    if not isinstance(value, list):
        _fail(path, f'expected a list of {what}, found {_type_name(value)} {_show(value)}')
    if nonempty and not value:
        _fail(path, f'expected a non-empty list of {what}, found []')
    return value


# --------------------------------------------------------------------------
# Parsing proper
# --------------------------------------------------------------------------

_ROOT = '(top level)'
_TOP_KEYS = ('mission', 'formations')
_TOP_OPTIONAL = ('faults', 'geofence', 'disturbance')
_DISTURBANCE_KEYS = ('wind', 'gust_intensity', 'turbulence_altitude', 'drag_coefficient',
                     'odometry_noise', 'seed')
_FENCE_SHAPES = (str(FenceShape.BOX), str(FenceShape.CYLINDER))
_MISSION_KEYS = ('name', 'min_separation', 'min_altitude_separation', 'footprint_margin')
_MISSION_OPTIONAL = ('max_speed', 'min_sweep_period', 'sample_dt')
_FORMATION_KEYS = ('id', 'scheme', 'mass', 'agents', 'plan')
_FORMATION_OPTIONAL = ('relay_graph', 'feedforward', 'leader_blend')
_AGENT_KEYS = ('id', 'offset', 'initial_position')
_PLAN_KEYS = ('start', 'yaw', 'legs')
INTERACTIVE_PLAN = 'interactive'
"""``plan: interactive``: the formation waits on the ground for goals (the station's actions)."""
_PLAN_OPTIONAL = ('repeat',)
_LEG_KEYS: dict[Phase, tuple[str, ...]] = {
    Phase.JOIN: ('phase', 'duration'),
    Phase.HOVER: ('phase', 'duration'),
    Phase.RESHAPE: ('phase', 'duration'),
    Phase.TRACK: ('phase', 'to', 'speed'),
    Phase.SWEEP: ('phase', 'to', 'speed', 'amplitude', 'period'),
}
_RESHAPE_OPTIONAL = ('shape', 'spacing', 'offsets')
_RESHAPE_DT = 0.05
"""[s] sampling step of a reshape leg's transition check."""
_FAULT_KEYS: dict[FaultKind, tuple[tuple[str, ...], tuple[str, ...]]] = {
    # kind: (required, optional)
    FaultKind.CUT_UPLINK: (('at', 'kind', 'agent'), ('duration',)),
    FaultKind.CUT_RELAY: (('at', 'kind', 'from', 'to'), ('duration',)),
    FaultKind.STOP_STATION: (('at', 'kind', 'formation'), ()),
    FaultKind.RESTART_STATION: (('at', 'kind', 'formation'), ()),
}
_KILL_KEYS: dict[KillTarget, tuple[str, ...]] = {
    # target: the keys it needs besides at, kind and target; restart_after is optional
    KillTarget.AGENT: ('agent',),
    KillTarget.PLANT: ('agent',),
    KillTarget.STATION: ('formation',),
    KillTarget.RECORDER: (),
}


@dataclass(frozen=True)
class _Limits:
    min_separation: float
    max_speed: float
    min_sweep_period: float


def _parse(data: Any, source: str) -> Mission:
    top = _mapping(data, _ROOT, 'a mission document', _TOP_KEYS, _TOP_OPTIONAL)
    header = _mapping(top['mission'], 'mission', 'the mission header',
                      _MISSION_KEYS, _MISSION_OPTIONAL)

    name = header['name']
    if (not isinstance(name, str) or not MISSION_NAME_PATTERN.fullmatch(name)
            or len(name) > MAX_NAME_LENGTH):
        _fail('mission.name', f'expected a name of at most {MAX_NAME_LENGTH} letters, digits, '
                              f'_ . - (not starting with . or -), found {_show(name)}')
    min_separation = _length(header['min_separation'], 'mission.min_separation', positive=True)
    min_altitude_separation = _length(header['min_altitude_separation'],
                                      'mission.min_altitude_separation', positive=True)
    footprint_margin = _length(header['footprint_margin'], 'mission.footprint_margin',
                               nonnegative=True)
    max_speed = _number(header.get('max_speed', DEFAULT_MAX_SPEED), 'mission.max_speed',
                        positive=True)
    min_sweep_period = _number(header.get('min_sweep_period', DEFAULT_MIN_SWEEP_PERIOD),
                               'mission.min_sweep_period', positive=True)
    sample_dt = _number(header.get('sample_dt', DEFAULT_SAMPLE_DT), 'mission.sample_dt',
                        positive=True)
    limits = _Limits(min_separation, max_speed, min_sweep_period)

    raw_formations = _list(top['formations'], 'formations', 'formations')
    formations: list[FormationPlan] = []
    formation_paths: dict[int, str] = {}
    agent_paths: dict[int, str] = {}
    for index, raw in enumerate(raw_formations):
        path = f'formations[{index}]'
        formation = _parse_formation(raw, path, limits, agent_paths)
        if formation.id in formation_paths:
            _fail(f'{path}.id', f'formation {formation.id} is already defined by '
                                f'{formation_paths[formation.id]}')
        formation_paths[formation.id] = path
        formations.append(formation)

    mission = Mission(
        name=name,
        min_separation=min_separation,
        min_altitude_separation=min_altitude_separation,
        footprint_margin=footprint_margin,
        max_speed=max_speed,
        min_sweep_period=min_sweep_period,
        sample_dt=sample_dt,
        formations=tuple(formations),
        faults=(),
        source=source,
        geofence=_parse_geofence(top['geofence']) if 'geofence' in top else None,
        disturbance=(_parse_disturbance(top['disturbance']) if 'disturbance' in top
                     else None),
    )
    _check_plan_samples(mission)
    check_plan(mission)
    faults = _parse_faults(top.get('faults', []), mission)
    return replace(mission, faults=faults)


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


def _interval(value: Any, path: str) -> tuple[float, float]:
    """[min, max], two finite numbers with min < max."""
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or not all(_finite(v) and abs(v) <= MAX_LENGTH for v in value)
            or not value[0] < value[1]):
        _fail(path, f'expected [min, max], two finite numbers within +-{MAX_LENGTH:g} m with '
                    f'min < max, found {_show(value)}')
    return float(value[0]), float(value[1])


def _parse_disturbance(raw: Any) -> DisturbanceConfig:
    """``disturbance: {wind, gust_intensity, turbulence_altitude, drag_coefficient,
    odometry_noise: {position, velocity}, seed}``, every key optional."""
    path = 'disturbance'
    entry = _mapping(raw, path, 'the disturbance', (), _DISTURBANCE_KEYS)
    default = DisturbanceConfig()
    noise = _mapping(entry.get('odometry_noise', {}), f'{path}.odometry_noise',
                     'the odometry noise', (), ('position', 'velocity'))
    seed = entry.get('seed', 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**31:
        _fail(f'{path}.seed', f'expected an integer in [0, 2^31), found {_show(seed)}')
    try:
        return _disturbance(entry, noise, default, path, seed)
    except DisturbanceError as error:
        _fail(path, str(error))


def _disturbance(entry: dict[str, Any], noise: dict[str, Any], default: DisturbanceConfig,
                 path: str, seed: int) -> DisturbanceConfig:
    return DisturbanceConfig(
        wind=_vector3(entry.get('wind', default.wind), f'{path}.wind'),
        gust_intensity=_number(entry.get('gust_intensity', 0.0), f'{path}.gust_intensity',
                               nonnegative=True),
        turbulence_altitude=_number(entry.get('turbulence_altitude',
                                              default.turbulence_altitude),
                                    f'{path}.turbulence_altitude', positive=True),
        drag_coefficient=_number(entry.get('drag_coefficient', default.drag_coefficient),
                                 f'{path}.drag_coefficient', positive=True),
        noise_position=_number(noise.get('position', 0.0), f'{path}.odometry_noise.position',
                               nonnegative=True),
        noise_velocity=_number(noise.get('velocity', 0.0), f'{path}.odometry_noise.velocity',
                               nonnegative=True),
        seed=seed)


def _parse_geofence(raw: Any) -> Geofence:
    """``geofence: {box: {x: [min, max], y: [min, max]} | cylinder: {centre, radius},
    ceiling}``."""
    path = 'geofence'
    fence = _mapping(raw, path, 'the geofence', ('ceiling',), _FENCE_SHAPES)
    shapes = [shape for shape in _FENCE_SHAPES if shape in fence]
    if len(shapes) != 1:
        _fail(path, f'expected exactly one of {", ".join(_FENCE_SHAPES)}, found '
                    f'{", ".join(shapes) or "none"}')
    ceiling = _length(fence['ceiling'], f'{path}.ceiling', positive=True)
    shape = FenceShape(shapes[0])
    shape_path = f'{path}.{shape}'
    if shape == FenceShape.BOX:
        box = _mapping(fence[shape], shape_path, 'a box', ('x', 'y'))
        bounds: tuple[float, ...] = (*_interval(box['x'], f'{shape_path}.x'),
                                     *_interval(box['y'], f'{shape_path}.y'))
    else:
        cylinder = _mapping(fence[shape], shape_path, 'a cylinder', ('centre', 'radius'))
        centre = cylinder['centre']
        if (not isinstance(centre, (list, tuple)) or len(centre) != 2
                or not all(_finite(v) and abs(v) <= MAX_LENGTH for v in centre)):
            _fail(f'{shape_path}.centre', f'expected 2 finite numbers [x, y] within '
                                          f'+-{MAX_LENGTH:g} m, found {_show(centre)}')
        radius = _length(cylinder['radius'], f'{shape_path}.radius', positive=True)
        bounds = (float(centre[0]), float(centre[1]), radius)
    try:
        return Geofence(shape, bounds, ceiling)
    except GeofenceError as error:
        _fail(path, str(error))


def _parse_formation(raw: Any, path: str, limits: _Limits,
                     agent_paths: dict[int, str]) -> FormationPlan:
    entry = _mapping(raw, path, 'a formation', _FORMATION_KEYS, _FORMATION_OPTIONAL)
    formation_id = _identifier(entry['id'], f'{path}.id', 'a formation number')
    scheme = _choice(entry['scheme'], f'{path}.scheme', tuple(Scheme), 'a control scheme')
    mass = _number(entry['mass'], f'{path}.mass', positive=True)

    agents: list[AgentSpec] = []
    for index, raw_agent in enumerate(_list(entry['agents'], f'{path}.agents', 'agents')):
        agent_path = f'{path}.agents[{index}]'
        agent_entry = _mapping(raw_agent, agent_path, 'an agent', _AGENT_KEYS)
        agent_id = _identifier(agent_entry['id'], f'{agent_path}.id', 'a quadcopter number')
        if agent_id in agent_paths:
            _fail(f'{agent_path}.id', f'quadcopter {agent_id} is already used by '
                                      f'{agent_paths[agent_id]}; numbers are global')
        agent_paths[agent_id] = agent_path
        offset = _position(agent_entry['offset'], f'{agent_path}.offset')
        initial = _position(agent_entry['initial_position'], f'{agent_path}.initial_position')
        for other_index, other in enumerate(agents):
            gap = math.dist(offset, other.offset)
            if gap < limits.min_separation:
                _fail(f'{agent_path}.offset',
                      f'expected at least mission.min_separation = {limits.min_separation:g} m '
                      f'from every other offset of the formation, found {gap:.3g} m from '
                      f'quadcopter {other.id} ({path}.agents[{other_index}].offset = '
                      f'{list(other.offset)})')
        agents.append(AgentSpec(agent_id, offset, initial))

    relay_graph = _parse_relay_graph(entry.get('relay_graph', {}), f'{path}.relay_graph',
                                     tuple(agent.id for agent in agents), formation_id)
    feedforward = entry.get('feedforward', True)
    if not isinstance(feedforward, bool):
        _fail(f'{path}.feedforward', f'expected true or false, found {_show(feedforward)}')
    if 'leader_blend' in entry and not feedforward:
        _fail(f'{path}.leader_blend', 'expected only with feedforward: true (the paper\'s law '
                                      'flies its track legs at constant speed)')
    blend = (_number(entry.get('leader_blend', DEFAULT_LEADER_BLEND), f'{path}.leader_blend',
                     nonnegative=True) if feedforward else 0.0)
    if entry['plan'] == INTERACTIVE_PLAN:
        return FormationPlan(formation_id, scheme, mass, tuple(agents), relay_graph,
                             ground_point(agents), 0.0, (), feedforward, blend,
                             interactive=True)
    if isinstance(entry['plan'], str):
        _fail(f'{path}.plan', f'expected a plan (start, yaw, legs) or {INTERACTIVE_PLAN!r}, '
                              f'found {_show(entry["plan"])}')
    start, yaw, legs = _parse_plan(entry['plan'], f'{path}.plan', limits, agents, blend)
    return FormationPlan(formation_id, scheme, mass, tuple(agents), relay_graph,
                         start, yaw, legs, feedforward, blend)


def ground_point(agents: Sequence[AgentSpec]) -> Vector3:
    """Where an interactive formation's virtual leader is on the ground [m; world]: the
    mean over its agents of ``initial_position - offset`` in x and y, at z = 0 (the point
    whose slots are nearest, in the mean, to where the quadcopters stand)."""
    xy = np.mean([np.subtract(a.initial_position, a.offset)[:2] for a in agents], axis=0)
    return (float(xy[0]), float(xy[1]), 0.0)


def _parse_relay_graph(raw: Any, path: str, agent_ids: tuple[int, ...],
                       formation_id: int) -> tuple[tuple[int, tuple[int, ...]], ...]:
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        _fail(path, f'expected a mapping quadcopter -> list of neighbours, found '
                    f'{_type_name(raw)} {_show(raw)}')
    members = f'the agents of formation {formation_id}: {", ".join(map(str, agent_ids))}'
    graph: list[tuple[int, tuple[int, ...]]] = []
    for key, value in raw.items():
        key_path = f'{path}[{_show(key)}]'
        if not isinstance(key, int) or isinstance(key, bool) or key not in agent_ids:
            _fail(key_path, f'expected a key among {members}; found {_show(key)}')
        if not isinstance(value, list):
            _fail(key_path, f'expected a list of neighbours, found {_type_name(value)} '
                            f'{_show(value)}')
        neighbours: list[int] = []
        for index, neighbour in enumerate(value):
            neighbour_path = f'{key_path}[{index}]'
            if (not isinstance(neighbour, int) or isinstance(neighbour, bool)
                    or neighbour not in agent_ids):
                _fail(neighbour_path, f'expected a neighbour among {members}; found '
                                      f'{_show(neighbour)}')
            if neighbour == key:
                _fail(neighbour_path, f'quadcopter {key} cannot relay to itself')
            if neighbour in neighbours:
                _fail(neighbour_path, f'neighbour {neighbour} is listed twice')
            neighbours.append(neighbour)
        graph.append((key, tuple(neighbours)))
    return tuple(sorted(graph))


def _parse_plan(raw: Any, path: str, limits: _Limits, agents: Sequence[AgentSpec],
                blend: float) -> tuple[Vector3, float, tuple[Leg, ...]]:
    """The plan's start, yaw and legs; ``blend`` is the formation's ``leader_blend`` [s]
    (0: constant-speed track legs).

    With ``repeat: N`` the legs after the join are flown N times, the legs of every
    repetition parsed and checked again from where the previous one ended (its
    position, time and offsets), so the result is the plan written out in full and
    every check of the loader and of :func:`~.checks.check_plan` sees every
    repetition.  The repeated legs must end at ``start``, where they begin: a
    repetition is the same flight again, never one that drifts.
    """
    plan = _mapping(raw, path, 'a plan', _PLAN_KEYS, _PLAN_OPTIONAL)
    start = _position(plan['start'], f'{path}.start')
    yaw = _number(plan['yaw'], f'{path}.yaw')
    raw_legs = _list(plan['legs'], f'{path}.legs', 'legs')
    repeat = (_repeat_count(plan['repeat'], f'{path}.repeat') if 'repeat' in plan else 1)

    offsets = [agent.offset for agent in agents]  # as reshape legs leave them
    ids = [agent.id for agent in agents]
    legs: list[Leg] = []

    def fly(indices: range, repetition: str) -> None:
        position, time = (legs[-1].end, legs[-1].end_time) if legs else (start, 0.0)
        for index in indices:
            leg_path = f'{path}.legs[{index}]'
            try:
                leg = _parse_leg(raw_legs[index], leg_path, index, position, time, limits,
                                 offsets, ids, blend)
            except _FieldError as error:
                raise _FieldError(error.path, repetition + error.detail) from None
            if not leg.end_time <= MAX_MISSION_TIME:
                _fail(leg_path, f'{repetition}expected the plan to end by t = '
                                f'{MAX_MISSION_TIME:g} s, found this {leg.phase} leg ending at '
                                f't = {leg.end_time:.6g} s')
            legs.append(leg)
            position, time = leg.end, leg.end_time

    fly(range(len(raw_legs)), '')
    if repeat > 1:
        _check_repeatable(legs, start, repeat, f'{path}.repeat')
        for k in range(2, repeat + 1):
            fly(range(1, len(raw_legs)), f'in repetition {k} of {repeat} (plan.repeat): ')
    return start, yaw, tuple(legs)


def _repeat_count(value: Any, path: str) -> int:
    """``plan.repeat``: how many times the legs after the join are flown, an integer >= 1."""
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        _fail(path, f'expected how many times the legs after the join are flown (an integer '
                    f'>= 1), found {_type_name(value)} {_show(value)}')
    return value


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


def _parse_reshape(entry: dict[str, Any], path: str, time: float, position: Vector3,
                   offsets: list[Vector3], limits: _Limits, ids: Sequence[int]) -> Leg:
    """A reshape leg: the VL holds while the slots fly from ``offsets`` into the new shape.

    ``offsets`` (the formation's offsets before the leg, of the agents ``ids``)
    become those after it.
    """
    duration = _number(entry['duration'], f'{path}.duration', positive=True,
                       at_most=MAX_RESHAPE_SAMPLES * _RESHAPE_DT, unit=' s (the transition '
                       f'check samples a reshape every {_RESHAPE_DT:g} s)')
    if ('shape' in entry) == ('offsets' in entry):
        _fail(path, 'expected exactly one of shape (with spacing) or offsets (one per agent)')
    shape = ''
    explicit: list[Vector3] = []
    spacing = 0.0
    if 'shape' in entry:
        shape = _choice(entry['shape'], f'{path}.shape', NAMED_SHAPES, 'a shape')
        if 'spacing' not in entry:
            _fail(f'{path}.spacing', f'missing; a {shape} needs a spacing [m]')
        spacing = _length(entry['spacing'], f'{path}.spacing', positive=True)
    else:
        raw = _list(entry['offsets'], f'{path}.offsets', 'offsets')
        explicit = [_position(v, f'{path}.offsets[{k}]') for k, v in enumerate(raw)]
    try:
        target, name = requested_offsets(shape, explicit, spacing, ids,
                                         np.array(offsets, dtype=float))
    except ReshapeError as error:
        _fail(path, str(error))
    table = SlotTable.fixed(ids, np.array(offsets, dtype=float),
                            name).reshaped(target, name, 0.0, duration)
    check = check_transition(table, lambda tau: np.asarray(position, dtype=float),
                             min_separation=limits.min_separation, dt=_RESHAPE_DT)
    if not check.accepted:
        _fail(path, f'expected a transition that keeps the separations, found '
                    f'{check.reason}')
    after = [(float(x), float(y), float(z)) for x, y, z in target]
    offsets[:] = after
    return Leg(Phase.RESHAPE, time, duration, position, position, shape=name,
               offsets=tuple(after))


def _parse_leg(raw: Any, path: str, index: int, position: Vector3, time: float,
               limits: _Limits, offsets: list[Vector3], ids: Sequence[int],
               blend: float = 0.0) -> Leg:
    if not isinstance(raw, dict):
        _fail(path, f'expected a leg (a mapping with a phase: {", ".join(FLIGHT_PHASES)}), found '
                    f'{_type_name(raw)} {_show(raw)}')
    if 'phase' not in raw:
        _fail(f'{path}.phase', f'missing; every leg needs a phase: {", ".join(FLIGHT_PHASES)}')
    phase = _choice(raw['phase'], f'{path}.phase', FLIGHT_PHASES, 'a leg phase')
    entry = _mapping(raw, path, f'a {phase} leg', _LEG_KEYS[phase],
                     _RESHAPE_OPTIONAL if phase == Phase.RESHAPE else ())

    if index == 0 and phase != Phase.JOIN:
        _fail(f'{path}.phase', f'expected the first leg to be join (the VL holds at '
                               f'plan.start while the agents take off and form up), '
                               f'found {phase}')
    if index > 0 and phase == Phase.JOIN:
        _fail(f'{path}.phase', 'expected join only as the first leg; use hover to hold '
                               'later in the plan')

    if phase in (Phase.JOIN, Phase.HOVER):
        duration = _number(entry['duration'], f'{path}.duration', positive=True)
        return Leg(phase, time, duration, position, position)
    if phase == Phase.RESHAPE:
        return _parse_reshape(entry, path, time, position, offsets, limits, ids)

    end = _position(entry['to'], f'{path}.to')
    speed = _number(entry['speed'], f'{path}.speed', positive=True)
    length = math.dist(position, end)
    if length == 0.0:
        _fail(f'{path}.to', f'expected a point other than the leg start {list(position)} '
                            f'(the end of the previous leg); use hover to hold a point')
    duration = length / speed
    if not 0.0 < duration <= MAX_MISSION_TIME:
        _fail(f'{path}.speed', f'expected a leg of a duration |to - start| / speed in (0, '
                               f'{MAX_MISSION_TIME:g}] s, found {length:.6g} m / {speed:g} m/s '
                               f'= {duration:.6g} s')

    if phase == Phase.TRACK:
        if speed > limits.max_speed:
            _fail(f'{path}.speed', f'expected at most mission.max_speed = '
                                   f'{limits.max_speed:g} m/s, found {speed:g} m/s')
        if blend == 0.0:
            return Leg(phase, time, duration, position, end, speed)
        leg = Leg(phase, time, duration, position, end, speed, blend=min(blend, 0.5 * duration))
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

    amplitude = _length(entry['amplitude'], f'{path}.amplitude', positive=True)
    period = _number(entry['period'], f'{path}.period', positive=True)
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
    leg = Leg(phase, time, duration, position, end, speed, amplitude, period)
    if leg.peak_speed > limits.max_speed:
        _fail(f'{path}.speed', f'expected a peak VL speed sqrt(speed^2 + '
                               f'(2 pi amplitude / period)^2) of at most mission.max_speed = '
                               f'{limits.max_speed:g} m/s, found {leg.peak_speed:.3g} m/s')
    return leg


def _fault_agent(entry: dict[str, Any], path: str, key: str, agents: set[int]) -> int:
    """The quadcopter named by ``entry[key]``; it must be in the mission."""
    value = _identifier(entry[key], f'{path}.{key}', 'a quadcopter number')
    if value not in agents:
        _fail(f'{path}.{key}', f'expected a quadcopter of the mission '
                               f'({", ".join(map(str, sorted(agents)))}), found {value}')
    return value


def _parse_faults(raw: Any, mission: Mission) -> tuple[Fault, ...]:
    if raw is None:
        raw = []
    entries = _list(raw, 'faults', 'faults', nonempty=False)
    agents = {agent_id for formation in mission.formations for agent_id in formation.agent_ids}
    formation_ids = set(mission.formation_ids)
    faults: list[tuple[str, Fault]] = []
    for index, raw_fault in enumerate(entries):
        path = f'faults[{index}]'
        if not isinstance(raw_fault, dict):
            _fail(path, f'expected a fault (a mapping with at and kind), found '
                        f'{_type_name(raw_fault)} {_show(raw_fault)}')
        if 'kind' not in raw_fault:
            _fail(f'{path}.kind', f'missing; every fault needs a kind: {", ".join(FaultKind)}')
        kind = _choice(raw_fault['kind'], f'{path}.kind', tuple(FaultKind), 'a fault kind')
        if kind == FaultKind.KILL:
            faults.append((path, _parse_kill(raw_fault, path, mission, agents, formation_ids)))
            continue
        required, optional = _FAULT_KEYS[kind]
        entry = _mapping(raw_fault, path, f'a {kind} fault', required, optional)
        at = _number(entry['at'], f'{path}.at', nonnegative=True)
        if at > mission.duration:
            _fail(f'{path}.at', f'expected a mission time within the mission (0 to '
                                f'{mission.duration:.6g} s), found {at:g} s')
        duration = (_number(entry['duration'], f'{path}.duration', positive=True,
                            at_most=MAX_MISSION_TIME, unit=' s')
                    if 'duration' in entry else None)

        if kind == FaultKind.CUT_UPLINK:
            fault = Fault(at, kind, agent=_fault_agent(entry, path, 'agent', agents),
                          duration=duration)
        elif kind == FaultKind.CUT_RELAY:
            source = _fault_agent(entry, path, 'from', agents)
            target = _fault_agent(entry, path, 'to', agents)
            if source == target:
                _fail(f'{path}.to', f'expected a quadcopter other than from = {source}')
            fault = Fault(at, kind, from_agent=source, to_agent=target, duration=duration)
        else:
            formation = _identifier(entry['formation'], f'{path}.formation', 'a formation number')
            if formation not in formation_ids:
                _fail(f'{path}.formation', f'expected a formation of the mission '
                                           f'({", ".join(map(str, sorted(formation_ids)))}), '
                                           f'found {formation}')
            fault = Fault(at, kind, formation=formation)
        faults.append((path, fault))

    faults.sort(key=lambda item: item[1].at)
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


def _kill_label(fault: Fault) -> str:
    if fault.target == KillTarget.RECORDER:
        return 'recorder'
    if fault.target == KillTarget.STATION:
        return f'station of formation {fault.formation}'
    return f'{fault.target} of quadcopter {fault.agent}'


def _parse_kill(raw: dict[str, Any], path: str, mission: Mission, agents: set[int],
                formation_ids: set[int]) -> Fault:
    """A ``kill`` fault: ``target`` says which further keys it needs (:data:`_KILL_KEYS`)."""
    if 'target' not in raw:
        _fail(f'{path}.target', f'missing; a kill needs a target: {", ".join(KillTarget)}')
    target = _choice(raw['target'], f'{path}.target', tuple(KillTarget), 'a kill target')
    entry = _mapping(raw, path, f'a kill of the {target}',
                     ('at', 'kind', 'target', *_KILL_KEYS[target]), ('restart_after',))
    at = _number(entry['at'], f'{path}.at', nonnegative=True)
    if at > mission.duration:
        _fail(f'{path}.at', f'expected a mission time within the mission (0 to '
                            f'{mission.duration:.6g} s), found {at:g} s')
    restart_after = None
    if 'restart_after' in entry:
        restart_after = _number(entry['restart_after'], f'{path}.restart_after', positive=True)
        if at + restart_after > mission.duration:
            _fail(f'{path}.restart_after', f'expected a restart within the mission (at + '
                                           f'restart_after <= {mission.duration:.6g} s), found '
                                           f'{at:g} + {restart_after:g} s')
    agent = formation = None
    if 'agent' in entry:
        agent = _fault_agent(entry, path, 'agent', agents)
    if 'formation' in entry:
        formation = _identifier(entry['formation'], f'{path}.formation', 'a formation number')
        if formation not in formation_ids:
            _fail(f'{path}.formation', f'expected a formation of the mission '
                                       f'({", ".join(map(str, sorted(formation_ids)))}), '
                                       f'found {formation}')
    return Fault(at, FaultKind.KILL, agent=agent, formation=formation, target=str(target),
                 restart_after=restart_after)


def parse_live_fault(raw: Any, mission: Mission) -> Fault:
    """One fault asked for during a run (``tools/qf_fault.py``), checked as a mission's.

    :param raw: a fault mapping as in ``faults:`` without ``at`` (it applies now).
    :param mission: the mission flown.
    :return: the fault, with ``at`` = 0 (the caller sets the time it applies).
    :raises MissionError: as :func:`parse_mission` would, the path starting ``fault``.
    """
    if not isinstance(raw, dict):
        raise MissionError('live fault', 'fault', f'expected a mapping, found {_type_name(raw)}')
    if 'at' in raw:
        raise MissionError('live fault', 'fault.at', 'a live fault applies now: give no at')
    try:
        (fault,) = _parse_faults([{**raw, 'at': 0}], mission)
    except _FieldError as error:
        raise MissionError('live fault', error.path.replace('faults[0]', 'fault'),
                           error.detail) from None
    return fault
