#!/usr/bin/env python3
"""Write docs/faults.md from the bags the fault tests left in a folder.

    QF_FAULT_BAGS=/tmp/fault-bags python -m pytest test/integration/test_failover_flight.py ...
    python tools/fault_table.py /tmp/fault-bags [--out docs/faults.md]

Each test leaves its runs in ``BAGS/<test>/``; the newest bag of each is measured
by ``qf_analysis.fault_table`` (switch times, distances, refusals). Without
``--out`` the table is printed; with it, the rows already in that file of the tests
without a bag in BAGS are kept. Exit codes: 0 written, 1 no bag of any fault test
found, 2 BAGS is not a folder.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from qf_analysis.fault_table import fault_rows, fault_table, merge_rows, table_rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("bags", type=Path, help="folder with one sub-folder per fault test")
    parser.add_argument("--out", type=Path, help="write the table here (default: print it)")
    args = parser.parse_args(argv)
    if not args.bags.is_dir():
        print(f"fault_table: {args.bags} is not a folder", file=sys.stderr)
        return 2
    rows = fault_rows(args.bags)
    if not rows:
        print(f"fault_table: no bag of a fault test under {args.bags} (expected sub-folders "
              "failover, separation, bad_inputs, chaos, malformed_bytes, overrun, disk_full)",
              file=sys.stderr)
        return 1
    if args.out is not None and args.out.is_file():
        rows = merge_rows(rows, table_rows(args.out.read_text()))
    text = fault_table(rows, "python tools/fault_table.py BAGS --out docs/faults.md")
    if args.out is None:
        print(text, end="")
    else:
        args.out.write_text(text)
        print(f"fault_table: {len(rows)} rows written to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
