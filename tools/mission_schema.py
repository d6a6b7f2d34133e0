#!/usr/bin/env python3
"""Write the JSON Schema of mission files, exported from the loader's pydantic models.

    python tools/mission_schema.py [--out FILE] [--check]

The schema is ``qf_mission.mission_schema.json_schema()`` (draft 2020-12): the keys,
types, bounds and the legs by ``phase`` and faults by ``kind`` that ``load_mission``
checks before qf's own checks (``docs/mission-format.md``). It is written to
``--out``, by default ``docs/mission.schema.json``, where an editor's YAML extension
finds it through the first line of a mission file::

    # yaml-language-server: $schema=../docs/mission.schema.json

``--check`` writes nothing and exits 1 when the file differs from what the models
export now (run it after changing a model). Exit codes: 0 written or up to date,
1 out of date, 2 bad arguments.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from qf_mission.mission_schema import json_schema_text

SCHEMA = Path(__file__).resolve().parents[1] / 'docs' / 'mission.schema.json'
"""Where the schema is kept in the repository."""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='mission_schema.py', description='Write the JSON Schema of mission files.')
    parser.add_argument('--out', type=Path, default=SCHEMA,
                        help='where to write it (default docs/mission.schema.json)')
    parser.add_argument('--check', action='store_true',
                        help='write nothing; exit 1 if the file is not what the models export')
    args = parser.parse_args(argv)
    text = json_schema_text()
    if args.check:
        current = args.out.read_text(encoding='utf-8') if args.out.exists() else ''
        if current != text:
            print(f'{args.out}: out of date; run python tools/mission_schema.py',
                  file=sys.stderr)
            return 1
        print(f'{args.out}: up to date')
        return 0
    args.out.write_text(text, encoding='utf-8')
    print(f'{args.out}: written ({len(text.splitlines())} lines)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
