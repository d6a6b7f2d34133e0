"""How a mission file's refused field reads: pydantic's first error as qf words it.

pydantic reports where an error is as its ``loc`` (field names, list indices, dict
keys, the tags of discriminated unions, ``'[key]'``) and what it is as its ``type``
(``missing``, ``extra_forbidden``, ``greater_than``, ``union_tag_invalid`` ...).
:func:`refusal` follows the ``loc`` through the models of :mod:`~.mission_schema`
to the field path of the document (``formations[1].plan.legs[2].duration``: the
tags dropped, dict keys as ``[key]``) and words the error from the markers beside
the type there (:class:`~.mission_schema.Says`, :class:`~.mission_schema.SaysNumber`,
:class:`~.mission_schema.SaysTag`) or the ``what`` and keys of the model:

* ``formations[0].mass: expected a finite number > 0, found str '2.0'``
* ``formations[0].plan.legs[1].sped: unknown key 'sped' in a track leg; allowed keys:
  phase, to, speed``
* ``formations[0].agents[2].offset: expected 3 finite numbers within +-1e+06 m, found
  [1, 'a', 3]`` (an entry's error is the vector's)
* ``faults[0].kind: expected a fault kind: one of cut_uplink, ...; found 'jam_gps'``

This module does not import rclpy.
"""

from __future__ import annotations

import re
import reprlib
import types
from dataclasses import dataclass
from functools import cache
from typing import Annotated, Any, Union, get_args, get_origin

from annotated_types import Ge, Gt, Le
from pydantic import Tag, ValidationError
from pydantic.fields import FieldInfo
from pydantic_core import ErrorDetails

from qf_mission.mission_schema import FileMapping, Says, SaysNumber, SaysTag


class FieldError(ValueError):
    """A field of a mission failed a check: its path and what was wrong (no source yet)."""

    def __init__(self, path: str, detail: str) -> None:
        super().__init__(path, detail)
        self.path = path
        self.detail = detail


ROOT = '(top level)'
"""The path of the document itself."""


def refusal(error: ValidationError, data: Any, root: Any, path: str) -> FieldError:
    """The :class:`FieldError` of ``error``'s first error (an unknown key before a
    missing one of the same mapping), ``data`` validated as ``root`` at ``path``."""
    errors = error.errors(include_url=False)
    first = errors[0]
    if first['type'] == 'missing':
        first = next((e for e in errors if e['type'] in ('extra_forbidden', 'invalid_key')
                      and e['loc'][:-1] == first['loc'][:-1]), first)
    try:
        return _worded(first, data, root, path)
    except (LookupError, TypeError, ValueError, AttributeError):  # a loc the walk misses
        where = ''.join(f'[{show(part)}]' for part in first['loc'])
        return FieldError(f'{path}{where}' or ROOT,
                          f'{first["msg"]}, found {show(first["input"])}')


@dataclass(frozen=True)
class _Place:
    """Where an error is: its field path, the keys into the data, the type and its
    markers; ``exact``: the error's input is the value there (not a part of it)."""

    path: str
    keys: tuple[Any, ...]
    type: Any
    meta: tuple[Any, ...]
    exact: bool = True


def _worded(error: ErrorDetails, data: Any, root: Any, path: str) -> FieldError:
    kind, loc = error['type'], tuple(error['loc'])
    if kind in ('missing', 'extra_forbidden', 'invalid_key'):
        place = _walk(root, loc[:-1], path, None)
        key = error['input'] if kind == 'invalid_key' else loc[-1]
        required, optional = _keys(place.type)
        if kind == 'missing':
            return FieldError(_join(place.path, key), f'missing; {place.type.what} requires '
                              f'keys {", ".join(required)}' + (f' (optional: '
                              f'{", ".join(optional)})' if optional else ''))
        return FieldError(_join(place.path, key), f'unknown key {show(key)} in '
                          f'{place.type.what}; allowed keys: {", ".join(required + optional)}')
    place = _walk(root, loc, path, error['input'] if loc[-1:] == ('[key]',) else None)
    value = error['input'] if place.exact else _at(data, place.keys)
    where = place.path or ROOT
    for marker in place.meta:
        if isinstance(marker, SaysNumber):
            return FieldError(where, _number(marker, place.meta, kind, value))
        if isinstance(marker, Says):
            return FieldError(where, marker.template.format(type=type_name(value),
                                                            value=show(value)))
        if isinstance(marker, SaysTag):
            tags = ", ".join(marker.tags)
            if not isinstance(value, dict):
                return FieldError(where, f'expected {marker.noun} (a mapping with a '
                                  f'{marker.key}: {tags}), found {type_name(value)} '
                                  f'{show(value)}')
            if marker.key not in value:
                return FieldError(_join(where, marker.key), f'missing; {marker.needs}: {tags}')
            return FieldError(_join(where, marker.key), f'expected {marker.what}: one of '
                              f'{tags}; found {show(value[marker.key])}')
    required, optional = _keys(place.type)
    return FieldError(where, f'expected {place.type.what} (a mapping with keys '
                      f'{", ".join(required + optional)}), found {type_name(value)} '
                      f'{show(value)}')


def _number(says: SaysNumber, meta: tuple[Any, ...], kind: str, value: Any) -> str:
    """A number's refusal (today's words of qf's number checks) from its bounds."""
    low = next((m for m in meta if isinstance(m, (Gt, Ge))), None)
    bound = (f' > {low.gt:g}' if isinstance(low, Gt) else f' >= {low.ge:g}' if low else '')
    if kind in ('greater_than', 'greater_than_equal'):
        return f'expected a finite number{bound}, found {show(value)}'
    if kind == 'less_than_equal':
        high = next(m for m in meta if isinstance(m, Le))
        return f'expected at most {high.le:g}{says.unit}, found {show(value)}'
    return f'expected a finite number{bound}, found {type_name(value)} {show(value)}'


def _walk(root: Any, loc: tuple[Any, ...], path: str, key: Any) -> _Place:
    """Follow ``loc`` (pydantic's: field names, list indices, dict keys, union tags and
    ``'[key]'``) through the types from ``root``; the first ``whole`` marker on the way
    is where the error is.  ``key``: the dict key an error at ``'[key]'`` is about."""
    kind, meta = _unwrap(root)
    keys: tuple[Any, ...] = ()
    whole: _Place | None = None
    for index, part in enumerate(loc):
        if part == '[key]' and index == len(loc) - 1:
            break  # stepped into the key's type already
        if _is_model(kind):
            kind, meta = _field_type(_fields(kind)[part])
            path, keys = _join(path, part), (*keys, part)
        elif _is_union(kind):
            kind, meta = _unwrap(_member(kind, part))
        elif get_origin(kind) is dict:
            key_type, value_type = get_args(kind)
            at_key = loc[index + 1:] == ('[key]',)
            part = key if at_key else part
            path, keys = f'{path}[{show(part)}]', (*keys, part)
            kind, meta = _unwrap(key_type if at_key else value_type)
        elif get_origin(kind) is list:
            path, keys = f'{path}[{part}]', (*keys, part)
            kind, meta = _unwrap(get_args(kind)[0])
        else:
            raise LookupError(part)
        if whole is None and any(isinstance(m, Says) and m.whole for m in meta):
            whole = _Place(path, keys, kind, meta, exact=False)
    return whole or _Place(path, keys, kind, meta)


def _unwrap(kind: Any) -> tuple[Any, tuple[Any, ...]]:
    """``kind`` without ``Annotated`` and ``| None``, and the markers it had."""
    meta: tuple[Any, ...] = ()
    while True:
        if get_origin(kind) is Annotated:
            meta, kind = (*meta, *kind.__metadata__), kind.__origin__
        elif _is_union(kind) and len(get_args(kind)) == 2 and type(None) in get_args(kind):
            kind = next(arg for arg in get_args(kind) if arg is not type(None))
        else:
            return kind, meta


def _is_union(kind: Any) -> bool:
    return get_origin(kind) in (Union, types.UnionType)


def _is_model(kind: Any) -> bool:
    return isinstance(kind, type) and issubclass(kind, FileMapping)


@cache
def _fields(model: type[FileMapping]) -> dict[str, FieldInfo]:
    """A model's fields by their key in the file (``from``, not ``from_``)."""
    return {field.alias or name: field for name, field in model.model_fields.items()}


def _keys(model: type[FileMapping]) -> tuple[list[str], list[str]]:
    """A model's required and optional keys, each in their order."""
    fields = _fields(model)
    return ([key for key, f in fields.items() if f.is_required()],
            [key for key, f in fields.items() if not f.is_required()])


def _field_type(field: FieldInfo) -> tuple[Any, tuple[Any, ...]]:
    kind, meta = _unwrap(field.annotation)
    return kind, (*field.metadata, *meta)


def _member(union: Any, tag: Any) -> Any:
    """The member of a discriminated union that pydantic's loc ``tag`` names (its
    ``Tag``)."""
    return next(member for member in get_args(union)
                if any(isinstance(m, Tag) and m.tag == tag for m in _unwrap(member)[1]))


def _at(data: Any, keys: tuple[Any, ...]) -> Any:
    for key in keys:
        data = data[key]
    return data


def _join(path: str, key: Any) -> str:
    """``path.key`` for a key that is a name, else ``path[key]``."""
    if isinstance(key, str) and re.fullmatch(r'[A-Za-z_][A-Za-z0-9_]*', key):
        return f'{path}.{key}' if path else key
    return f'{path}[{show(key)}]' if path else show(key)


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


def show(value: Any) -> str:
    """Short repr of a found value for error messages."""
    text = _SHORT_REPR.repr(value)
    return text if len(text) <= 80 else text[:77] + '...'


def type_name(value: Any) -> str:
    """The type of a found value as a message names it (``null`` for None)."""
    return 'null' if value is None else type(value).__name__
