"""Mutated shipped missions: each is refused with its field named, or loads valid.

Property (issue 18, item 5): take a shipped mission (``missions/*.yaml``), mutate it
(drop keys; swap a value's type among str, int, float, bool, list, mapping and null;
NaN, inf, huge, negative and zero numbers; duplicate list entries, agent ids and YAML
keys; unicode names and keys; YAML-level oddities: unhashable keys, deep nesting,
aliases, tags, huge integer literals), write it out and load it with
:func:`~qf_mission.load_mission`, the loader ``tools/run_mission.py``
uses.  Then either

* it is refused with a :class:`~qf_mission.MissionError` whose path
  names the field (a path into the mutated document, or ``(file)`` with the line
  and column for a file that is no YAML mapping), or
* it loads, and the mission is valid: every number finite, every id a uint32 of the
  messages, the virtual leader finite on the check grid, and the mission written
  back as a mapping parses again to the same mission.

Nothing else may escape the loader (no KeyError, TypeError, OverflowError,
RecursionError, numpy or scipy errors).

The run is deterministic (``derandomize``, no example database) and bounded for the
unit tests; ``QF_MUTATION_EXAMPLES=5000 pytest test/unit/test_mission_mutations.py``
searches harder (examples per mission).
"""

from __future__ import annotations

import ast
import copy
import dataclasses
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from qf_core.vocabulary import FenceShape, Phase
from qf_mission import (
    Fault,
    FaultKind,
    FormationPlan,
    Leg,
    Mission,
    MissionError,
    VirtualLeaderTrajectory,
    load_mission,
    parse_mission,
    plan_times,
)
from qf_mission.disturbance import DisturbanceConfig
from qf_mission.geofence import Geofence
from qf_mission.mission_file import INTERACTIVE_PLAN

MISSIONS = Path(__file__).resolve().parents[2] / 'missions'
SHIPPED = sorted(MISSIONS.glob('*.yaml'))
DOCUMENTS = {path.name: yaml.safe_load(path.read_text(encoding='utf-8')) for path in SHIPPED}
"""The shipped missions as decoded, by file name."""
EXAMPLES = int(os.environ.get('QF_MUTATION_EXAMPLES', '50'))
"""Examples per shipped mission and test (the unit-test run keeps the file under a minute)."""
ID_MAX = 2**32 - 1
"""The largest quadcopter or formation number the messages carry (``uint32``)."""

MUTATIONS = settings(
    derandomize=True, database=None, deadline=None, max_examples=EXAMPLES,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                           HealthCheck.filter_too_much])
"""Fixed examples (a seed derived from the test), no database, no deadline."""


# --------------------------------------------------------------------------
# What a mutation may put in
# --------------------------------------------------------------------------

SPECIAL_NUMBERS: tuple[Any, ...] = (
    math.nan, math.inf, -math.inf, 1e308, -1e308, 2**70, -(2**70), 10**400, -(10**400),
    2**31, 2**32, 2**63, 2**64, 0, 0.0, -0.0, -1, -1.5, 5e-324, -5e-324, 1e-300, 1e300,
    1, 7, True, False)
WORDS = ('join', 'track', 'sweep', 'hover', 'reshape', 'servo', 'model_following',
         'cut_uplink', 'cut_relay', 'stop_station', 'restart_station', 'kill', 'agent',
         'plant', 'station', 'recorder', 'triangle', 'parallelogram', 'line', 'grid',
         'polygon', 'box', 'cylinder', 'custom', 'none', '', '5', '1e3', 'nan', 'true')
UNICODE = ('é', 'ｍission', 'οffset', 'quad١', '名前', '\u202e', 'ß', 'İ', 'Ⅻ', '🚁',
           'test_short\u0301', 'a\u200bb', '\t', ' ')

unicode_text = st.one_of(
    st.sampled_from(UNICODE),
    st.text(st.characters(codec='utf-8', exclude_categories=('Cs',)), max_size=8))
numbers = st.one_of(st.sampled_from(SPECIAL_NUMBERS), st.integers(), st.floats())
scalars = st.one_of(st.none(), st.booleans(), numbers, st.sampled_from(WORDS), unicode_text)
keys = st.one_of(st.sampled_from(WORDS), unicode_text, st.integers(-3, 9), st.none(),
                 st.booleans(), st.floats(allow_nan=False))
values = st.recursive(
    scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                     st.dictionaries(keys, inner, max_size=3)),
    max_leaves=8)
vectors = st.lists(numbers, min_size=0, max_size=4)

# optional sections the shipped missions rarely have, with mutated values (each draw a
# fresh object: later mutations change the tree in place)
sections: dict[str, Any] = {
    'geofence': st.one_of(
        st.fixed_dictionaries({'box': st.fixed_dictionaries({'x': vectors, 'y': vectors}),
                               'ceiling': numbers}),
        st.fixed_dictionaries({'cylinder': st.fixed_dictionaries(
            {'centre': vectors, 'radius': numbers}), 'ceiling': numbers}),
        st.fixed_dictionaries({'box': st.builds(lambda: {'x': [-1e3, 1e3], 'y': [-1e3, 1e3]}),
                               'ceiling': numbers})),
    'disturbance': st.fixed_dictionaries({}, optional={
        'wind': vectors, 'gust_intensity': numbers, 'turbulence_altitude': numbers,
        'drag_coefficient': numbers, 'seed': numbers,
        'odometry_noise': st.fixed_dictionaries({}, optional={'position': numbers,
                                                              'velocity': numbers})}),
    'faults': st.lists(st.fixed_dictionaries(
        {'at': numbers, 'kind': st.sampled_from([str(kind) for kind in FaultKind])},
        optional={'agent': numbers, 'formation': numbers, 'from': numbers, 'to': numbers,
                  'duration': numbers, 'target': st.sampled_from(WORDS),
                  'restart_after': numbers}), max_size=3),
}
header_sections = {name: numbers for name in ('max_speed', 'min_sweep_period', 'sample_dt')}
formation_sections = {'leader_blend': numbers, 'feedforward': scalars,
                      'relay_graph': st.dictionaries(keys, st.lists(numbers, max_size=3),
                                                     max_size=3)}


# --------------------------------------------------------------------------
# Mutations of the decoded document
# --------------------------------------------------------------------------

Node = tuple[Any, ...]


def nodes(tree: Any, path: Node = ()) -> list[Node]:
    """The paths of every node of ``tree``, the root ``()`` first."""
    found = [path]
    if isinstance(tree, dict):
        for key, value in tree.items():
            found += nodes(value, (*path, key))
    elif isinstance(tree, list):
        for index, value in enumerate(tree):
            found += nodes(value, (*path, index))
    return found


def at(tree: Any, path: Node) -> Any:
    for key in path:
        tree = tree[key]
    return tree


def put(tree: Any, path: Node, value: Any) -> Any:
    """``tree`` with the node at ``path`` replaced (the root itself when ``path`` is ())."""
    if not path:
        return value
    at(tree, path[:-1])[path[-1]] = value
    return tree


def retyped(value: Any, kind: str) -> Any:
    """``value`` as another type, its content kept where it can be."""
    if kind == 'str':
        return str(value)
    if kind == 'int':
        return int(value) if isinstance(value, float) and math.isfinite(value) else 1
    if kind == 'float':
        if not isinstance(value, int):
            return 1.5
        try:
            return float(value)
        except OverflowError:  # an int beyond the floats
            return math.copysign(math.inf, value)
    if kind == 'bool':
        return bool(value)
    if kind == 'list':
        return list(value) if isinstance(value, dict) else [value]
    if kind == 'dict':
        return dict(enumerate(value)) if isinstance(value, list) else {'value': value}
    return None


def scaled(value: float, scale: float) -> float:
    """``value * scale``, or ``value`` where an int beyond the floats cannot be scaled."""
    try:
        return value * scale
    except OverflowError:
        return value


@st.composite
def mutated(draw: st.DrawFn, tree: Any) -> Any:
    """One mutation of ``tree`` (changed in place where it can be; the result returned)."""
    paths = nodes(tree)
    kind = draw(st.sampled_from(('drop', 'replace', 'retype', 'number', 'insert', 'rename',
                                 'duplicate', 'same_agent_id', 'unicode_name', 'section')))
    if kind == 'drop':
        mappings = [p for p in paths if isinstance(at(tree, p), dict) and at(tree, p)]
        if mappings:
            mapping = at(tree, draw(st.sampled_from(mappings)))
            del mapping[draw(st.sampled_from(list(mapping)))]
    elif kind == 'replace':
        tree = put(tree, draw(st.sampled_from(paths)), draw(values))
    elif kind == 'retype':
        path = draw(st.sampled_from(paths))
        kinds = ('str', 'int', 'float', 'bool', 'list', 'dict', 'none')
        tree = put(tree, path, retyped(at(tree, path), draw(st.sampled_from(kinds))))
    elif kind == 'number':
        leaves = [p for p in paths if isinstance(at(tree, p), (int, float))
                  and not isinstance(at(tree, p), bool)]
        if leaves:
            path = draw(st.sampled_from(leaves))
            scale = draw(st.sampled_from((-1.0, 0.0, 1e-9, 1e6, 1e300)))
            changed = st.just(scaled(at(tree, path), scale))
            tree = put(tree, path, draw(st.one_of(numbers, changed)))
    elif kind == 'insert':
        mappings = [p for p in paths if isinstance(at(tree, p), dict)]
        if mappings:
            at(tree, draw(st.sampled_from(mappings)))[draw(keys)] = draw(values)
    elif kind == 'rename':
        named = [p for p in paths if p and isinstance(p[-1], str)]
        if named:
            path = draw(st.sampled_from(named))
            parent, old = at(tree, path[:-1]), path[-1]
            new = draw(st.one_of(st.sampled_from(UNICODE).map(lambda u, o=old: o + u),
                                 st.just(old.upper()), st.just(old.replace('o', 'ο')), keys))
            parent[new] = parent.pop(old)
    elif kind == 'duplicate':
        lists = [p for p in paths if isinstance(at(tree, p), list) and at(tree, p)]
        if lists:
            entries = at(tree, draw(st.sampled_from(lists)))
            copied = copy.deepcopy(entries[draw(st.integers(0, len(entries) - 1))])
            entries.insert(draw(st.integers(0, len(entries))), copied)
    elif kind == 'same_agent_id':
        agents = [p for p in paths if len(p) >= 2 and p[-2] == 'agents'
                  and isinstance(at(tree, p), dict) and 'id' in at(tree, p)]
        if len(agents) >= 2:
            one, other = draw(st.lists(st.sampled_from(agents), min_size=2, max_size=2,
                                       unique=True))
            at(tree, one)['id'] = at(tree, other)['id']
    elif kind == 'unicode_name':
        header = tree.get('mission') if isinstance(tree, dict) else None
        if isinstance(header, dict):
            name = str(header.get('name', ''))
            header['name'] = draw(st.one_of(unicode_text,
                                            unicode_text.map(lambda u, n=name: n + u)))
    else:
        target = draw(st.sampled_from(('top', 'header', 'formation')))
        if target == 'top' and isinstance(tree, dict):
            name = draw(st.sampled_from(sorted(sections)))
            tree[name] = draw(sections[name])
        elif target == 'header' and isinstance(tree, dict) and isinstance(
                tree.get('mission'), dict):
            name = draw(st.sampled_from(sorted(header_sections)))
            tree['mission'][name] = draw(header_sections[name])
        else:
            formations = [p for p in paths if len(p) == 2 and p[0] == 'formations'
                          and isinstance(at(tree, p), dict)]
            if formations:
                name = draw(st.sampled_from(sorted(formation_sections)))
                at(tree, draw(st.sampled_from(formations)))[name] = draw(
                    formation_sections[name])
    return tree


# --------------------------------------------------------------------------
# Mutations of the YAML text
# --------------------------------------------------------------------------

_KEY_LINE = re.compile(r'^(?P<indent>\s*(?:- )*)(?P<key>[^\s\-?:#][^:#]*?):(?P<rest>(?: .*)?)$')
DEEP = '[' * 5000 + ']' * 5000
LAUGHS = ('&a0 [x, x, x, x, x, x, x, x, x, x]' + ''.join(
    f', &a{k} [' + ', '.join([f'*a{k - 1}'] * 10) + ']' for k in range(1, 9)))
ODD_VALUES = (
    DEEP, '&r [*r]', '&m {a: *m}', '!!binary aGVsbG8=', '!!timestamp 2001-12-14',
    '!!set {a, b}', '!!python/tuple [1, 2]', '!!python/name:os.system', '!!omap [a: 1]',
    '!!float 1e400', '!!int 0b101', '!!str 5', '!custom x', '{<<: [1]}', '*undefined',
    '1' * 400, '1' * 5000, '0x' + 'f' * 4000, '-.inf', '.NaN', '0o17', '1_000', '2001-12-14',
    '~', '"\\x00"', "'\u202e'", '[' + LAUGHS + ']')


@st.composite
def text_mutated(draw: st.DrawFn, text: str) -> str:
    """One change of the YAML text: a duplicate key, an odd key or value, odd bytes."""
    lines = text.split('\n')
    keyed = [i for i, line in enumerate(lines) if _KEY_LINE.match(line)]
    kind = draw(st.sampled_from(('duplicate_key', 'odd_key', 'odd_value', 'prefix')))
    if kind == 'prefix' or not keyed:
        return draw(st.sampled_from(('\ufeff', '\x07', '%YAML 1.1\n---\n', '--- !!map\n',
                                     '---\n...\n---\n', '- ', ' '))) + text
    index = draw(st.sampled_from(keyed))
    match = _KEY_LINE.match(lines[index])
    assert match is not None
    indent, key, rest = match['indent'], match['key'], match['rest']
    if kind == 'duplicate_key':  # the same key again in the same mapping
        lines.insert(index + 1, ' ' * len(indent) + f'{key}:{rest}')
    elif kind == 'odd_key':
        odd = draw(st.sampled_from(('[a, b]', '{a: 1}', '? [x]\n' + ' ' * len(indent),
                                    '!!binary aGk=', '*undefined', '<<', '"\\ud800"')))
        lines[index] = f'{indent}{odd}:{rest}'
    else:
        lines[index] = f'{indent}{key}: {draw(st.sampled_from(ODD_VALUES))}'
    return '\n'.join(lines)


# --------------------------------------------------------------------------
# The verdicts
# --------------------------------------------------------------------------

FLOAT_WORDS = {'inf': math.inf, '-inf': -math.inf, 'nan': math.nan}
"""The reprs of float keys that are no Python literals."""


def tokens(path: str, first: bool = True) -> list[Any] | None:
    """The keys of a loader's field path (``a.b[0]['k']``, ``'k'.b``), or None if it does not
    parse (``first``: ``path`` starts the field path, so its key has no ``.`` or ``[]``)."""
    if not path:
        return []
    word = re.match(r'([A-Za-z_][A-Za-z0-9_]*)' if first else r'\.([A-Za-z_][A-Za-z0-9_]*)', path)
    if word:
        rest = tokens(path[word.end():], first=False)
        if rest is not None:
            return [word[1], *rest]
    bracketed = not first or path.startswith('[')
    for end in range(1, len(path) + 1):  # a literal key, [in brackets] after the first
        if bracketed and (path[0] != '[' or path[end - 1] != ']'):
            continue
        text = path[1:end - 1] if bracketed else path[:end]
        try:
            key = FLOAT_WORDS[text] if text in FLOAT_WORDS else ast.literal_eval(text)
        except (ValueError, SyntaxError, MemoryError, RecursionError):
            continue
        rest = tokens(path[end:], first=False)
        if rest is not None:
            return [key, *rest]
    return None


def names_a_field(document: Any, path: str) -> bool:
    """Whether each part of ``path`` leads into ``document`` (its last key may be missing)."""
    for part in path.split(', '):
        keys = tokens(part)
        if not keys:
            return False
        node = document
        for depth, key in enumerate(keys):
            try:
                node = node[key]
            except (KeyError, IndexError, TypeError):
                if depth != len(keys) - 1:
                    return False
    return True


def as_mapping(mission: Mission) -> dict[str, Any]:
    """The mission as the mapping a file decodes to (reshape legs with explicit offsets)."""
    header = {name: getattr(mission, name) for name in (
        'name', 'min_separation', 'min_altitude_separation', 'footprint_margin',
        'max_speed', 'min_sweep_period', 'sample_dt')}
    data: dict[str, Any] = {'mission': header,
                            'formations': [formation_mapping(f) for f in mission.formations],
                            'faults': [fault_mapping(f) for f in mission.faults]}
    if mission.geofence is not None:
        data['geofence'] = fence_mapping(mission.geofence)
    if mission.disturbance is not None:
        data['disturbance'] = disturbance_mapping(mission.disturbance)
    return data


def formation_mapping(formation: FormationPlan) -> dict[str, Any]:
    entry: dict[str, Any] = {
        'id': formation.id, 'scheme': str(formation.scheme), 'mass': formation.mass,
        'agents': [{'id': a.id, 'offset': list(a.offset),
                    'initial_position': list(a.initial_position)} for a in formation.agents],
        'relay_graph': {agent: list(sources) for agent, sources in formation.relay_graph},
        'feedforward': formation.feedforward,
        'plan': INTERACTIVE_PLAN if formation.interactive else {
            'start': list(formation.start), 'yaw': formation.yaw,
            'legs': [leg_mapping(leg) for leg in formation.legs]}}
    if formation.feedforward:
        entry['leader_blend'] = formation.leader_blend
    return entry


def leg_mapping(leg: Leg) -> dict[str, Any]:
    if leg.phase in (Phase.JOIN, Phase.HOVER):
        return {'phase': str(leg.phase), 'duration': leg.duration}
    if leg.phase == Phase.RESHAPE:
        return {'phase': str(leg.phase), 'duration': leg.duration,
                'offsets': [list(offset) for offset in leg.offsets]}
    entry = {'phase': str(leg.phase), 'to': list(leg.end), 'speed': leg.speed}
    if leg.phase == Phase.SWEEP:
        entry.update(amplitude=leg.amplitude, period=leg.period)
    return entry


def fault_mapping(fault: Fault) -> dict[str, Any]:
    entry: dict[str, Any] = {'at': fault.at, 'kind': str(fault.kind)}
    for name, key in (('agent', 'agent'), ('formation', 'formation'), ('from_agent', 'from'),
                      ('to_agent', 'to'), ('duration', 'duration'), ('target', 'target'),
                      ('restart_after', 'restart_after')):
        if getattr(fault, name) is not None:
            entry[key] = getattr(fault, name)
    return entry


def fence_mapping(fence: Geofence) -> dict[str, Any]:
    b = list(fence.bounds)
    if fence.shape == FenceShape.BOX:
        return {'box': {'x': b[:2], 'y': b[2:]}, 'ceiling': fence.ceiling}
    return {'cylinder': {'centre': b[:2], 'radius': b[2]}, 'ceiling': fence.ceiling}


def disturbance_mapping(config: DisturbanceConfig) -> dict[str, Any]:
    return {'wind': list(config.wind), 'gust_intensity': config.gust_intensity,
            'turbulence_altitude': config.turbulence_altitude,
            'drag_coefficient': config.drag_coefficient, 'seed': config.seed,
            'odometry_noise': {'position': config.noise_position,
                               'velocity': config.noise_velocity}}


def numbers_of(value: Any, name: str = 'mission') -> list[tuple[str, Any]]:
    """Every (field, number) in a mission's dataclasses, tuples and lists."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return [item for field in dataclasses.fields(value)
                for item in numbers_of(getattr(value, field.name), f'{name}.{field.name}')]
    if isinstance(value, (tuple, list)):
        return [item for k, v in enumerate(value) for item in numbers_of(v, f'{name}[{k}]')]
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return [(name, value)]
    return []


def assert_valid(mission: Mission) -> None:
    """A loaded mission is one the loader accepts again and whose numbers are usable."""
    for name, number in numbers_of(mission):
        assert math.isfinite(number), f'{name} = {number!r} in a loaded mission'
    for formation in mission.formations:
        assert 1 <= formation.id <= ID_MAX
        assert all(1 <= agent.id <= ID_MAX for agent in formation.agents)
    planned = mission.planned()  # an interactive formation has no plan to sample
    times = plan_times(planned, mission.sample_dt) if planned.formations else np.zeros(1)
    for formation in planned.formations:
        slots = (VirtualLeaderTrajectory(formation).sample_many(times)[:, np.newaxis, :]
                 + formation.offsets[np.newaxis, :, :])
        assert np.all(np.isfinite(slots)), f'formation {formation.id}: non-finite slots'
    again = parse_mission(as_mapping(mission), source=mission.source)
    assert normalised(again) == normalised(mission)


def normalised(mission: Mission) -> Mission:
    """``mission`` with its reshape legs' shape names dropped (written back as offsets)."""
    return dataclasses.replace(mission, formations=tuple(
        dataclasses.replace(f, legs=tuple(dataclasses.replace(leg, shape='')
                                          for leg in f.legs)) for f in mission.formations))


def check_verdict(path: Path, text: str, document: Any) -> None:
    """Load ``text`` from ``path``: a refusal naming the field, or a valid mission."""
    path.write_text(text, encoding='utf-8')
    try:
        mission = load_mission(path)
    except MissionError as error:
        assert error.detail, str(error)
        assert str(error).startswith(f'{path}: {error.path}: '), str(error)
        if error.path == '(file)':
            assert re.search(r'line \d+, column \d+|cannot read', error.detail), str(error)
        elif error.path != '(top level)':
            assert names_a_field(document, error.path), (
                f'{error.path!r} names no field of the mutated document: {error}')
        return
    assert_valid(mission)


def dumped(tree: Any) -> str:
    return yaml.safe_dump(tree, allow_unicode=True, sort_keys=False, default_flow_style=False)


@pytest.fixture(scope='module')
def scratch(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp('mutations')


def mutants(document: Any) -> st.SearchStrategy[Any]:
    """1 to 3 mutations in a row of ``document`` (a fresh copy each example)."""
    def chain(count: int) -> st.SearchStrategy[Any]:
        strategy: st.SearchStrategy[Any] = st.builds(copy.deepcopy, st.just(document))
        for _ in range(count):
            strategy = strategy.flatmap(mutated)
        return strategy
    return st.integers(1, 3).flatmap(chain)


# --------------------------------------------------------------------------
# The properties
# --------------------------------------------------------------------------

@pytest.mark.parametrize('name', sorted(DOCUMENTS))
@MUTATIONS
@given(data=st.data())
def test_mutated_mission_is_refused_with_its_field_named_or_loads_valid(
        name: str, data: st.DataObject, scratch: Path) -> None:
    tree = data.draw(mutants(DOCUMENTS[name]), label='mutated document')
    check_verdict(scratch / f'data_{name}', dumped(tree), tree)


@pytest.mark.parametrize('name', sorted(DOCUMENTS))
@MUTATIONS
@given(data=st.data())
def test_mutated_mission_text_is_refused_with_its_line_or_field_named_or_loads_valid(
        name: str, data: st.DataObject, scratch: Path) -> None:
    tree = data.draw(st.one_of(st.just(DOCUMENTS[name]), mutants(DOCUMENTS[name])),
                     label='mutated document')
    text = data.draw(text_mutated(dumped(tree)), label='mutated text')
    check_verdict(scratch / f'text_{name}', text, tree)


# --------------------------------------------------------------------------
# What the search found, kept as plain cases
# --------------------------------------------------------------------------

LAUGH_LEVELS = 9
"""Levels of the alias bomb below: ten aliases of the level under each, 10**9 leaves."""
BOMB = ('[&a0 [x, x, x, x, x, x, x, x, x, x]' + ''.join(
    f', &a{k} [' + ', '.join([f'*a{k - 1}'] * 10) + ']' for k in range(1, LAUGH_LEVELS)) + ']')
SEPARATION = '  min_separation: 5.0'
MARGIN = '  footprint_margin: 5.0'
TRACK = '{phase: track, to: [30, 60, 12], speed: 3.0}'
HOVER = '{phase: hover, duration: 15}                  # 25.0'

# (case, mission file, (old, new) text replacements, field path, detail regex)
FOUND: list[tuple[str, str, list[tuple[str, str]], str, str]] = [
    ('list_as_key', 'test_short.yaml', [(SEPARATION, '  [a, b]: 5.0')], '(file)',
     'line 7, column 3: expected a key that is a number or a word, found a list'),
    ('mapping_as_key', 'test_short.yaml', [(SEPARATION, '  {a: 1}: 5.0')], '(file)',
     'line 7, column 3: .*found a mapping'),
    ('integer_of_5000_digits', 'test_short.yaml', [(SEPARATION, SEPARATION[:-3] + '1' * 5000)],
     '(file)', 'line 7, column 19: expected a value of tag:yaml.org,2002:int.*4300 digits'),
    ('integer_beyond_the_floats', 'test_short.yaml',
     [(SEPARATION, SEPARATION[:-3] + '1' * 400)], 'mission.min_separation',
     'expected a finite number > 0, found int <an integer of 1326 bits>'),
    ('hex_integer_of_16000_bits', 'test_short.yaml',
     [(SEPARATION, SEPARATION[:-3] + '0x' + 'f' * 4000)], 'mission.min_separation',
     '<an integer of 16000 bits>'),
    ('month_13', 'test_short.yaml', [(SEPARATION, SEPARATION[:-3] + '2001-13-45')], '(file)',
     'line 7, column 19: expected a value of tag:yaml.org,2002:timestamp.*month'),
    ('empty_int_tag', 'test_short.yaml', [(SEPARATION, SEPARATION[:-3] + "!!int ''")],
     '(file)', 'line 7, column 19: expected a value of tag:yaml.org,2002:int'),
    ('bool_tag_of_a_word', 'test_short.yaml', [(SEPARATION, SEPARATION[:-3] + '!!bool maybe')],
     '(file)', 'line 7, column 19: expected a value of tag:yaml.org,2002:bool'),
    ('timestamp_tag_of_a_word', 'test_short.yaml',
     [(SEPARATION, SEPARATION[:-3] + '!!timestamp abc')], '(file)', 'line 7, column 19'),
    ('float_tag_of_a_word', 'test_short.yaml', [(SEPARATION, SEPARATION[:-3] + '!!float x')],
     '(file)', 'line 7, column 19: expected a value of tag:yaml.org,2002:float'),
    ('nesting_5000_deep', 'test_short.yaml',
     [(SEPARATION, SEPARATION[:-3] + '[' * 5000 + ']' * 5000)], '(file)',
     'line 7, column 49: expected lists and mappings nested at most 32 deep'),
    ('alias_bomb', 'test_short.yaml', [(SEPARATION, SEPARATION[:-3] + BOMB)],
     'mission.min_separation', r"found list \[\['x', 'x'"),
    ('recursive_alias', 'test_short.yaml', [(SEPARATION, SEPARATION[:-3] + '&r [*r, *r, *r]')],
     'mission.min_separation', r'found list \[\[\['),
    ('control_character', 'test_short.yaml', [(SEPARATION, SEPARATION[:-3] + '\x07')], '(file)',
     'line 7, column 19: unacceptable character #x0007'),
    ('agent_id_beyond_uint32', 'test_short.yaml', [('{id: 3,', '{id: 4294967296,')],
     'formations[0].agents[2].id', 'an integer >= 1 and <= 4294967295'),
    ('offset_of_1e308_m', 'test_short.yaml',
     [('offset: [20, 20, 0]', 'offset: [1.0e+308, 20, 0]')], 'formations[0].agents[2].offset',
     r'within \+-1e\+06 m'),
    ('subnormal_speed', 'test_short.yaml', [('speed: 3.0', 'speed: 5.0e-324')],
     'formations[0].plan.legs[1].speed', r'\(0, 86400\] s, found .* = inf s'),
    ('hover_of_1e300_s', 'test_short.yaml', [(HOVER, '{phase: hover, duration: 1.0e+300} #')],
     'formations[0].plan.legs[2]', 'end by t = 86400 s, found this hover leg ending'),
    ('sample_dt_of_1e-300_s', 'test_short.yaml', [(MARGIN, MARGIN + '\n  sample_dt: 1.0e-300')],
     'mission.sample_dt', 'at most 100000 times'),
    ('plan_of_a_day_at_the_default_sample_dt', 'test_short.yaml',
     [(HOVER, '{phase: hover, duration: 86000} #')], 'formations[0].plan',
     'at most 100000 times.*raise mission.sample_dt'),
    ('sweep_period_of_5e-324_s', 'test_short.yaml',
     [(TRACK, '{phase: sweep, to: [30, 60, 10], speed: 3.0, amplitude: 1, period: 5.0e-324}'),
      (MARGIN, MARGIN + '\n  min_sweep_period: 5.0e-324\n  max_speed: 1.0e+308')],
     'formations[0].plan.legs[1].period', 'a finite number of half periods'),
    ('name_of_300_letters', 'test_short.yaml', [('name: test_short', 'name: ' + 'a' * 300)],
     'mission.name', 'at most 128 letters'),
    ('reshape_spacing_of_1e308_m', 'test_reshape.yaml', [('spacing: 20', 'spacing: 1.0e+308')],
     'formations[0].plan.legs[1].spacing', 'at most 1e\\+06 m'),
    ('reshape_of_a_day', 'test_reshape.yaml', [('duration: 8}', 'duration: 86400}')],
     'formations[0].plan.legs[1].duration', 'at most 600 s'),
    ('cut_of_1e300_s', 'test_reshape.yaml', [('duration: 14.0}', 'duration: 1.0e+300}')],
     'faults[0].duration', 'at most 86400 s'),
    # pydantic reprs a discriminator's tag it does not find, and Enum a value it refuses
    ('alias_bomb_as_a_fault_kind', 'test_reshape.yaml', [('kind: cut_uplink', 'kind: ' + BOMB)],
     'faults[0].kind', r"expected a fault kind: one of cut_uplink, .*; found \[\['x'"),
    ('alias_bomb_as_a_leg_phase', 'test_short.yaml', [('{phase: track', '{phase: ' + BOMB)],
     'formations[0].plan.legs[1].phase', r"expected a leg phase: one of join, .*found \[\["),
    ('alias_bomb_as_a_scheme', 'test_short.yaml', [('scheme: servo', 'scheme: ' + BOMB)],
     'formations[0].scheme', r"expected a control scheme: one of servo, .*found \[\["),
]


def edited(name: str, edits: list[tuple[str, str]]) -> str:
    text = (MISSIONS / name).read_text(encoding='utf-8')
    for old, new in edits:
        assert old in text, f'{old!r} is not in {name}'
        text = text.replace(old, new, 1)
    return text


@pytest.mark.parametrize(('name', 'edits', 'path', 'detail'),
                         [case[1:] for case in FOUND], ids=[case[0] for case in FOUND])
def test_file_the_search_broke_the_loader_with_is_refused_with_its_field_named(
        tmp_path: Path, name: str, edits: list[tuple[str, str]], path: str,
        detail: str) -> None:
    bad = tmp_path / 'bad.yaml'
    bad.write_text(edited(name, edits), encoding='utf-8')
    with pytest.raises(MissionError, match=re.escape(f'{bad}: {path}: ') + '.*' + detail):
        load_mission(bad)


def test_the_edits_of_the_found_cases_apply_to_a_mission_that_loads() -> None:
    for case, name, edits, _, _ in FOUND:
        assert all(old in edited(name, []) for old, _ in edits), case
        load_mission(MISSIONS / name)


def test_numbers_of_subnormal_size_in_a_track_load_as_a_valid_mission(tmp_path: Path) -> None:
    bad = tmp_path / 'tiny.yaml'
    bad.write_text(edited('test_short.yaml', [
        (TRACK, '{phase: track, to: [0, 60, 10.000000000000002], speed: 1.0e+300}'),
        (MARGIN, MARGIN + '\n  max_speed: 1.0e+308')]), encoding='utf-8')
    assert_valid(load_mission(bad))
