#!/usr/bin/env python3
"""Analyse a recorded qf run: metrics, a Markdown report and the paper's figures.

    python tools/analyze_bag.py bags/RUN [OTHER_RUN ...] [--out DIR]
    python tools/analyze_bag.py bags/RUN --export csv|parquet DIR

Other runs (e.g. the paper-exact run of the same mission, feed-forward off) are
read too, and the report's tracking table shows them beside RUN.

Writes into ``RUN/analysis/`` (or ``--out``): ``report.md`` (tables of metrics per
scheme and per formation, figures embedded by relative path), ``metrics.json``
(schema in ``qf_analysis.metrics.run_metrics``) and PNG figures after the paper's
Section 4 (Figs. 8-14), plus ``fig_failover_timeline.png`` when the run had a
command-source change or a station takeover. A figure whose phase is absent from
the run is skipped and the report says so. Messages that cannot be decoded (any
process may publish any bytes on a recorded topic) are left out and counted per
topic, in the report, ``metrics.json`` and the output here. The analysis itself
is the package ``qf_analysis``; this script parses the arguments and prints.

With ``--export FORMAT DIR`` it writes instead one flat table per topic into DIR
(CSV or Parquet, and ``export.json``: :mod:`qf_analysis.export`), the undecodable
messages skipped and counted as above.
Exit codes: 0 written, 2 bad input (missing folder, not a bag, no qf topics; an
unknown export format, a DIR that is not a writable folder or holds the tables already).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from qf_analysis.errors import InputError
from qf_analysis.export import export_bag, parse_format


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("bag", type=Path, help="bag folder of a run (bags/<UTC>_<mission>)")
    parser.add_argument("compare", type=Path, nargs="*",
                        help="other runs whose tracking the report shows beside this one")
    parser.add_argument("--out", type=Path, help="output folder (default: BAG/analysis)")
    parser.add_argument("--export", nargs=2, metavar=("FORMAT", "DIR"),
                        help="write one flat table per topic (FORMAT csv or parquet) into DIR "
                             "instead of the analysis")
    return parser.parse_args(argv)


def export(bag: Path, fmt: str, out: Path) -> int:
    """``--export``: the tables, what was skipped; 2 on bad input."""
    started = time.monotonic()
    try:
        done = export_bag(bag, out, parse_format(fmt))
    except InputError as error:
        print(f"analyze_bag: {error}", file=sys.stderr)
        return 2
    rows = sum(t.rows for t in done.tables)
    print(f"analyze_bag: exported {len(done.tables)} topics ({rows} rows) as {fmt.lower()} "
          f"to {out} in {time.monotonic() - started:.1f} s; index {done.manifest.name}")
    if done.skipped:
        print(f"analyze_bag: skipped {done.skipped.total} messages that could not be decoded "
              "(left out of the tables):")
        for line in done.skipped.lines():
            print(f"  {line}")
    for note in done.file_notes:
        print(f"analyze_bag: bag file damaged: {note}", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.export is not None:
        if args.compare or args.out is not None:
            print("analyze_bag: --export takes one run and no --out", file=sys.stderr)
            return 2
        return export(args.bag, args.export[0], Path(args.export[1]))
    # the analysis and its figures (matplotlib) are imported only for it: 150 MB, seconds
    from qf_analysis.report import ANALYSIS_DIR, analyze

    out = args.out if args.out is not None else args.bag / ANALYSIS_DIR
    started = time.monotonic()
    try:
        metrics, files = analyze(args.bag, out, args.compare)
    except InputError as error:
        print(f"analyze_bag: {error}", file=sys.stderr)
        return 2
    print(f"analyze_bag: wrote {len(files)} files to {out} in {time.monotonic() - started:.1f} s")
    for path in files:
        print(f"  {path}")
    skipped = metrics["skipped_messages"]
    if skipped:
        print(f"analyze_bag: skipped {sum(skipped.values())} messages that could not be decoded "
              "(left out of the analysis):")
        for topic, count in skipped.items():
            print(f"  {topic}: {count} ({metrics['skipped_reasons'][topic]['reason']})")
    for note in metrics["file_notes"]:
        print(f"analyze_bag: bag file damaged: {note}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
