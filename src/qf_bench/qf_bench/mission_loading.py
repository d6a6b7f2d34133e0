"""Benchmark of loading mission files: the pydantic structure checks against the hand-written ones.

``python -m qf_bench.mission_loading [--repeat R] [--before REV] [--fleet FxN ...]``
prints, for every shipped mission (``missions/*.yaml``) and generated fleet missions
(``tools/make_mission.py``, written to a temporary file), the time per load [ms] of:

* **yaml**: the strict YAML loader alone (the same code before and after);
* **structure**: pydantic's validation of the decoded document against
  :class:`qf_mission.mission_schema.MissionFile` (after only: before, the structure
  checks were interleaved with the others);
* **file checks**: ``parse_mission`` of the decoded document without the plan
  checks of :func:`~qf_mission.checks.check_plan` (structure, legs, reshapes, faults),
  before and after;
* **load_mission**: the whole load of the file, plan checks included, before and after;

and the cost of importing the schema modules (pydantic and the models) in a fresh
interpreter, beside that of ``import qf_mission``.

*Before* is ``mission_file.py`` as it was at ``--before`` (by default the last commit
whose ``mission_file.py`` does not use pydantic), run from its text beside today's
other modules, which it shares. Each figure is the best of ``repeat`` runs of as many
calls as take 0.2 s (:meth:`timeit.Timer.autorange`); the machine is shared, so the
least disturbed run is the closest to the code's cost. Speed is only printed, never
asserted.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import timeit
import types
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from unittest import mock

import yaml

from qf_mission import fleet_mission, mission_file
from qf_mission.mission_schema import MissionFile

from .procs import machine_line

ROOT = Path(__file__).resolve().parents[3]
MISSION_FILE = 'src/qf_mission/qf_mission/mission_file.py'


@dataclass(frozen=True)
class Row:
    """One mission's costs per load [ms]; None: not measured (no code before)."""

    name: str
    yaml_ms: float
    structure_ms: float
    checks_before_ms: float
    checks_after_ms: float
    load_before_ms: float
    load_after_ms: float


def best_ms(call: Callable[[], object], repeat: int) -> float:
    """Best of ``repeat`` runs of as many calls as take 0.2 s, per call [ms]."""
    timer = timeit.Timer(call)
    number, _ = timer.autorange()
    return 1e3 * min(timer.repeat(repeat=repeat, number=number)) / number


def before_revision() -> str:
    """The last commit whose ``mission_file.py`` does not import pydantic."""
    commits = subprocess.run(['git', '-C', str(ROOT), 'log', '--format=%H', '--', MISSION_FILE],
                             check=True, capture_output=True, text=True).stdout.split()
    for commit in commits:
        if 'pydantic' not in _text_at(commit):
            return commit
    raise SystemExit(f'no commit of {MISSION_FILE} without pydantic')


def _text_at(revision: str) -> str:
    return subprocess.run(['git', '-C', str(ROOT), 'show', f'{revision}:{MISSION_FILE}'],
                          check=True, capture_output=True, text=True).stdout


def module_before(revision: str) -> types.ModuleType:
    """``mission_file.py`` of ``revision`` as a module (importing today's other modules)."""
    module = types.ModuleType('qf_mission._mission_file_before')
    module.__file__ = f'{revision[:10]}:{MISSION_FILE}'
    sys.modules[module.__name__] = module  # its dataclasses look their module up
    exec(compile(_text_at(revision), module.__file__, 'exec'), module.__dict__)
    return module


@contextmanager
def without_plan_checks(*modules: types.ModuleType) -> Iterator[None]:
    """The modules' ``check_plan`` (the plan checks as a whole) does nothing."""
    with mock.patch.multiple(modules[0], check_plan=lambda mission: None):
        if len(modules) == 1:
            yield
        else:
            with without_plan_checks(*modules[1:]):
                yield


def missions(fleets: list[str], scratch: Path) -> list[Path]:
    """The shipped missions, then a file per generated fleet ``FxN``."""
    paths = sorted((ROOT / 'missions').glob('*.yaml'))
    for size in fleets:
        formations, agents = (int(n) for n in size.split('x'))
        path = scratch / f'fleet_{size}.yaml'
        path.write_text(yaml.safe_dump(fleet_mission(formations, agents), sort_keys=False),
                        encoding='utf-8')
        paths.append(path)
    return paths


def measure(paths: list[Path], before: types.ModuleType, repeat: int) -> list[Row]:
    """Every mission's costs, before and after measured one right after the other."""
    return [_row(path, before, repeat) for path in paths]


def _row(path: Path, before: types.ModuleType, repeat: int) -> Row:
    text = path.read_text(encoding='utf-8')
    data: Any = yaml.load(text, Loader=mission_file._StrictLoader)
    yaml_ms = best_ms(lambda: yaml.load(text, Loader=mission_file._StrictLoader), repeat)
    structure_ms = best_ms(lambda: MissionFile.model_validate(data), repeat)
    with without_plan_checks(before, mission_file):
        checks_before = best_ms(lambda: before.parse_mission(data), repeat)
        checks_after = best_ms(lambda: mission_file.parse_mission(data), repeat)
    return Row(path.stem, yaml_ms, structure_ms, checks_before, checks_after,
               best_ms(lambda: before.load_mission(path), repeat),
               best_ms(lambda: mission_file.load_mission(path), repeat))


def import_ms(repeat: int) -> tuple[float, float]:
    """[ms] of importing the schema modules (pydantic with them) and of ``import
    qf_mission`` as a whole, in a fresh interpreter (``-X importtime``), the best of
    ``repeat``."""
    schema, whole = [], []
    for _ in range(repeat):
        report = subprocess.run([sys.executable, '-X', 'importtime', '-c', 'import qf_mission'],
                                check=True, capture_output=True, text=True).stderr
        cumulative = {name.strip(): int(us) for us, name in re.findall(
            r'^import time:\s+\d+ \|\s+(\d+) \| (.+)$', report, flags=re.MULTILINE)}
        schema.append(sum(cumulative.get(f'qf_mission.{name}', 0)
                          for name in ('mission_schema', 'refusals')) / 1e3)
        whole.append(cumulative['qf_mission'] / 1e3)
    return min(schema), min(whole)


def table(rows: list[Row]) -> str:
    """The figures as a small text table [ms per load]."""
    lines = [f"{'mission':<26} {'yaml':>7} {'struct':>7} {'checks before':>13} "
             f"{'after':>7} {'load before':>11} {'after':>7} {'ratio':>6}", '-' * 92]
    lines += [f'{r.name:<26} {r.yaml_ms:>7.3f} {r.structure_ms:>7.3f} '
              f'{r.checks_before_ms:>13.3f} {r.checks_after_ms:>7.3f} '
              f'{r.load_before_ms:>11.3f} {r.load_after_ms:>7.3f} '
              f'{r.load_after_ms / r.load_before_ms:>5.2f}x' for r in rows]
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='python -m qf_bench.mission_loading',
        description='ms per load of every shipped mission, before and after pydantic')
    parser.add_argument('--repeat', type=int, default=5,
                        help='runs per figure; the best is printed (default 5)')
    parser.add_argument('--before', default=None,
                        help='revision of mission_file.py to compare with (default: the '
                             'last without pydantic)')
    parser.add_argument('--fleet', nargs='*', default=['20x10'], metavar='FxN',
                        help='generated fleet missions to add (default 20x10)')
    args = parser.parse_args(argv)
    revision = args.before or before_revision()
    before = module_before(revision)
    print(f'{machine_line()}; best of {args.repeat} runs; before: {revision[:10]}')
    with tempfile.TemporaryDirectory() as scratch:
        print(table(measure(missions(args.fleet, Path(scratch)), before, args.repeat)))
    schema, whole = import_ms(args.repeat)
    print(f'import of the schema modules (pydantic, the models): {schema:.1f} ms '
          f'of import qf_mission: {whole:.1f} ms')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
