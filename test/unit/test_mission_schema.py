"""The JSON Schema of mission files: exported from the loader's models, committed as
docs/mission.schema.json, and it holds every shipped mission as the loader does."""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path
from typing import Any, get_args

import pytest
import yaml
from jsonschema import Draft202012Validator
from pydantic import Tag

from qf_core.vocabulary import FLIGHT_PHASES, KillTarget, Scheme
from qf_mission import FaultKind, MissionError, parse_mission
from qf_mission.mission_schema import (
    NAMED_SHAPES,
    SCHEMA_DIALECT,
    FaultEntry,
    Kill,
    LegEntry,
    SchemeWord,
    json_schema,
    json_schema_text,
)
from qf_mission.reshape import NAMED_SHAPES as RESHAPE_SHAPES

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = sorted((ROOT / 'missions').glob('*.yaml'))
SCHEMA = ROOT / 'docs' / 'mission.schema.json'
VALIDATOR = Draft202012Validator(json.loads(SCHEMA.read_text(encoding='utf-8')))


def test_the_committed_schema_is_what_the_models_export_now() -> None:
    assert SCHEMA.read_text(encoding='utf-8') == json_schema_text(), (
        'docs/mission.schema.json is out of date: run python tools/mission_schema.py')


def test_the_schema_is_a_valid_draft_2020_12_schema() -> None:
    schema = json_schema()
    assert schema['$schema'] == SCHEMA_DIALECT
    Draft202012Validator.check_schema(schema)
    assert 'discriminator' not in SCHEMA.read_text(encoding='utf-8')  # OpenAPI, not JSON Schema


@pytest.mark.parametrize('path', MISSIONS, ids=lambda p: p.name)
def test_every_shipped_mission_validates_against_the_schema(path: Path) -> None:
    document = yaml.safe_load(path.read_text(encoding='utf-8'))
    errors = [f'{"/".join(map(str, e.absolute_path))}: {e.message}'
              for e in VALIDATOR.iter_errors(document)]
    assert errors == []


def words(union: Any) -> tuple[str, ...]:
    """The tags of a discriminated union's members, each the word its model takes."""
    says, found = get_args(union)[-1], []
    for member in get_args(get_args(union)[0]):
        model, *meta = get_args(member)
        tag = next(marker.tag for marker in meta if isinstance(marker, Tag))
        found.append(tag)
        if isinstance(model, type):  # not a nested union, which has a key of its own
            assert get_args(model.model_fields[says.key].annotation) == (tag,), model
    return tuple(found)


def test_the_words_of_the_schema_are_the_vocabulary() -> None:
    assert tuple(RESHAPE_SHAPES) == NAMED_SHAPES
    assert get_args(SchemeWord) == tuple(Scheme)
    assert words(LegEntry) == FLIGHT_PHASES
    assert words(FaultEntry) == tuple(FaultKind)
    assert words(Kill) == tuple(KillTarget)


TEST_SHORT = yaml.safe_load((ROOT / 'missions' / 'test_short.yaml').read_text(encoding='utf-8'))


def _set(path: tuple[Any, ...], value: Any) -> dict[str, Any]:
    data = copy.deepcopy(TEST_SHORT)
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return data


# (what, changed field, new value, the loader's field path)
BROKEN = [
    ('unknown key', ('mission', 'min_sep'), 3, 'mission.min_sep'),
    ('string number', ('formations', 0, 'mass'), '2.0', 'formations[0].mass'),
    ('bool number', ('mission', 'footprint_margin'), True, 'mission.footprint_margin'),
    ('zero duration', ('formations', 0, 'plan', 'legs', 0, 'duration'), 0,
     'formations[0].plan.legs[0].duration'),
    ('unknown phase', ('formations', 0, 'plan', 'legs', 1, 'phase'), 'loiter',
     'formations[0].plan.legs[1].phase'),
    ('key of another phase', ('formations', 0, 'plan', 'legs', 1, 'period'), 20.0,
     'formations[0].plan.legs[1].period'),
    ('two numbers for three', ('formations', 1, 'plan', 'start'), [0, 0],
     'formations[1].plan.start'),
    ('id beyond uint32', ('formations', 0, 'agents', 0, 'id'), 2**32,
     'formations[0].agents[0].id'),
    ('offset beyond 1000 km', ('formations', 0, 'agents', 0, 'offset'), [1e7, 0, 0],
     'formations[0].agents[0].offset'),
    ('unknown scheme', ('formations', 1, 'scheme'), 'pid', 'formations[1].scheme'),
    ('plan of another word', ('formations', 1, 'plan'), 'interactiv', 'formations[1].plan'),
    ('kill without a target', ('faults',), [{'at': 5, 'kind': 'kill', 'agent': 1}],
     'faults[0].target'),
    ('kill of the recorder naming an agent', ('faults',),
     [{'at': 5, 'kind': 'kill', 'target': 'recorder', 'agent': 1}], 'faults[0].agent'),
    ('name with a slash', ('mission', 'name'), 'my/mission', 'mission.name'),
    ('negative seed', ('disturbance',), {'seed': -1}, 'disturbance.seed'),
]


@pytest.mark.parametrize(('change', 'value', 'path'), [case[1:] for case in BROKEN],
                         ids=[case[0] for case in BROKEN])
def test_the_schema_refuses_what_the_loader_refuses_as_structure(
        change: tuple[Any, ...], value: Any, path: str) -> None:
    data = _set(change, value)
    with pytest.raises(MissionError, match=re.escape(f'unit.yaml: {path}: ')):
        parse_mission(data, source='unit.yaml')
    assert any(True for _ in VALIDATOR.iter_errors(data)), f'the schema takes {path} = {value!r}'


def test_a_mission_the_schema_takes_may_still_fail_qfs_own_checks() -> None:
    # structure is fine, meaning is not: the track goes back to where the leg starts
    data = _set(('formations', 0, 'plan', 'legs', 1, 'to'), TEST_SHORT['formations'][0][
        'plan']['start'])
    assert not any(True for _ in VALIDATOR.iter_errors(data))
    with pytest.raises(MissionError, match=r'legs\[1\]\.to: expected a point other than'):
        parse_mission(data, source='unit.yaml')
