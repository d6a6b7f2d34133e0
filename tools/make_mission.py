#!/usr/bin/env python3
"""Write a generated fleet mission: F formations of N quadcopters each.

    python tools/make_mission.py --formations F --agents N [--shape polygon|grid|line] [--out FILE]

The mission is built by ``qf_mission.fleet`` (layout, numbering,
relay graph and plan: ``docs/mission-format.md``, "Generated fleet missions").
The YAML text is checked with ``load_mission`` before it is written, to
``--out`` or to stdout, under a header comment that says how it was made. An
existing file is kept unless ``--force``. Exit codes: 0 written, 2 bad
arguments (the option is named) or an ``--out`` that exists, 1 when the
generated text fails the mission checks (a fault of the generator).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

import yaml

from qf_core.vocabulary import FleetPlan, FormationShape
from qf_mission import (
    MISSION_NAME_PATTERN,
    FleetError,
    Mission,
    MissionError,
    default_name,
    fleet,
    fleet_mission,
    load_mission,
    relay_range,
)

YAML_WIDTH = 99
"""Column at which the YAML emitter folds long flow lists."""


# --------------------------------------------------------------------------
# Arguments
# --------------------------------------------------------------------------

def count(text: str) -> int:
    """An integer >= 1 (``--formations``, ``--agents``)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, found {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, found {text!r}")
    return value


def shape(text: str) -> FormationShape:
    """One of the :class:`FormationShape` words."""
    for member in FormationShape:
        if text == member:
            return member
    raise argparse.ArgumentTypeError(f"expected one of {', '.join(FormationShape)}, "
                                     f"found {text!r}")


def spacing(text: str) -> float:
    """A distance [m], to the millimetre, of at least the missions' ``min_separation``."""
    try:
        value = round(float(text), 3)
    except (ValueError, OverflowError):
        value = math.nan
    least = fleet.MIN_SEPARATION
    if not (math.isfinite(value) and value >= least):
        raise argparse.ArgumentTypeError(f"expected a number of metres >= {least:g} (the "
                                         f"mission's min_separation), found {text!r}")
    return value


def mission_name(text: str) -> str:
    """A ``mission.name``: letters, digits, ``_ . -``, not starting with ``.`` or ``-``."""
    if not MISSION_NAME_PATTERN.fullmatch(text):
        raise argparse.ArgumentTypeError(f"expected letters, digits, _ . - (not starting with "
                                         f". or -), found {text!r}")
    return text


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--formations", required=True, type=count, metavar="F",
                        help="number of formations (>= 1)")
    parser.add_argument("--agents", required=True, type=count, metavar="N",
                        help="quadcopters per formation (>= 1)")
    parser.add_argument("--shape", type=shape, default=FormationShape.POLYGON,
                        metavar="{" + ",".join(FormationShape) + "}",
                        help="geometry of every formation (default polygon)")
    parser.add_argument("--spacing", type=spacing, default=fleet.DEFAULT_SPACING, metavar="M",
                        help=f"distance between neighbouring slots [m], to the millimetre, "
                             f">= {fleet.MIN_SEPARATION:g} (default {fleet.DEFAULT_SPACING:g})")
    parser.add_argument("--name", type=mission_name,
                        help="mission name, used in bag folder names "
                             "(default fleet-FxN-SHAPE)")
    parser.add_argument("--out", type=Path, metavar="FILE",
                        help="where to write the mission (default stdout)")
    parser.add_argument("--plan", choices=[str(p) for p in FleetPlan], default=str(FleetPlan.FULL),
                        help="full: join, climb, sweep, descend, hover (about 90 s); short: "
                             "join, climb, hover (27 s), for tests (default full)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing --out")
    args = parser.parse_args(argv)
    if args.name is None:
        args.name = default_name(args.formations, args.agents, args.shape)
    if args.out is not None:
        if args.out.is_dir():
            parser.error(f"--out: expected a file name, found the directory {args.out}")
        if args.out.exists() and not args.force:
            parser.error(f"--out: {args.out} exists; pass --force to overwrite it")
        if not args.out.parent.is_dir():
            parser.error(f"--out: expected an existing directory for {args.out}, found none "
                         f"at {args.out.parent}")
    return args


# --------------------------------------------------------------------------
# Text
# --------------------------------------------------------------------------

class _FlowList(list[Any]):
    """A list written on one line: ``[1, 2, 3]``."""


class _FlowDict(dict[Any, Any]):
    """A mapping written on one line: ``{id: 1, offset: [0, 0, 0]}``."""


class _Dumper(yaml.SafeDumper):
    """Safe dumper that writes :class:`_FlowList` and :class:`_FlowDict` in flow style."""


_Dumper.add_representer(_FlowList, lambda dumper, data: dumper.represent_sequence(
    "tag:yaml.org,2002:seq", data, flow_style=True))
_Dumper.add_representer(_FlowDict, lambda dumper, data: dumper.represent_mapping(
    "tag:yaml.org,2002:map", data, flow_style=True))


def _compact(value: Any, in_list: bool = False) -> Any:
    """Lists of scalars and, inside lists, mappings of those on one line (agents, legs)."""
    if isinstance(value, dict):
        items = {key: _compact(item) for key, item in value.items()}
        flat = all(not isinstance(item, (dict, list)) or isinstance(item, _FlowList)
                   for item in items.values())
        return _FlowDict(items) if in_list and flat else items
    if isinstance(value, list):
        if all(not isinstance(item, (dict, list)) for item in value):
            return _FlowList(value)
        return [_compact(item, in_list=True) for item in value]
    return value


def render(data: dict[str, Any], comment: list[str]) -> str:
    """The mission as YAML, under ``comment`` (one ``# `` line each)."""
    body = yaml.dump(_compact(data), Dumper=_Dumper, sort_keys=False, width=YAML_WIDTH)
    return "".join(f"# {line}\n" for line in comment) + body


def header(args: argparse.Namespace) -> list[str]:
    """How the file was made, and what it holds."""
    total = args.formations * args.agents
    return [
        "Generated by tools/make_mission.py; to make it again:",
        f"  python tools/make_mission.py --formations {args.formations} --agents {args.agents} "
        f"--shape {args.shape} --spacing {args.spacing:g} --name {args.name} --plan {args.plan}",
        f"{_counted(args.formations, 'formation')} of {_counted(args.agents, 'quadcopter')} "
        f"({'quad 1' if total == 1 else f'quads 1-{total}'}), {args.shape} slots "
        f"{args.spacing:g} m apart,",
        f"relay range delta = {relay_range(args.spacing):g} m (eq. 1).",
        "Format: docs/mission-format.md, Generated fleet missions.",
        "Units: m, s, rad, kg; world frame ENU, z up.",
    ]


def _counted(number: int, noun: str) -> str:
    return f"{number} {noun}" + ("" if number == 1 else "s")


# --------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------

def write_checked(text: str, out: Path | None, force: bool) -> Mission:
    """Check ``text`` with :func:`load_mission`, then put it at ``out`` (or on stdout).

    The text goes to a temporary file beside ``out`` first; only a file that
    loads is moved into place, so ``out`` never holds a mission that fails.

    :raises MissionError: the text fails the mission checks (nothing is written).
    :raises FileExistsError: ``out`` appeared meanwhile and ``force`` is off.
    """
    directory = out.parent if out is not None else Path(tempfile.gettempdir())
    with tempfile.NamedTemporaryFile("w", encoding="utf-8", dir=directory, prefix=".fleet-",
                                     suffix=".yaml", delete=False) as handle:
        handle.write(text)
    draft = Path(handle.name)
    try:
        mission = load_mission(draft)
        if out is None:
            sys.stdout.write(text)
        elif force:
            os.replace(draft, out)
        else:
            with out.open("x", encoding="utf-8") as target:  # "x": never an existing file
                target.write(text)
    finally:
        with contextlib.suppress(FileNotFoundError):
            draft.unlink()
    return mission


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        data = fleet_mission(args.formations, args.agents, args.shape, args.spacing, args.name,
                             args.plan)
    except FleetError as error:  # the argument types let nothing through that this refuses
        print(f"make_mission: {error}", file=sys.stderr)
        return 2
    text = render(data, header(args))
    try:
        mission = write_checked(text, args.out, args.force)
    except MissionError as error:
        print(f"make_mission: the generated mission fails its checks, nothing written: "
              f"{error.path}: {error.detail}", file=sys.stderr)
        return 1
    except FileExistsError:
        print(f"make_mission: --out: {args.out} exists; pass --force to overwrite it",
              file=sys.stderr)
        return 2
    where = "stdout" if args.out is None else str(args.out)
    quads = sum(len(formation.agents) for formation in mission.formations)
    print(f"make_mission: wrote {where}: mission {mission.name}, "
          f"{_counted(len(mission.formations), 'formation')}, {_counted(quads, 'quadcopter')}, "
          f"{mission.duration:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
