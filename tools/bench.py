#!/usr/bin/env python3
"""Benchmark qf: latency, real time per layout and fleet size, lockstep, recorder, analysis.

    python tools/bench.py [--quick] [--sizes 7,14,...] [--layouts per-node,...]
                          [--duration S] [--out bench.json] [--no-docs] [--keep-bags]

Prints a table, writes ``--out`` (default ``bench.json``) and, unless
``--no-docs``, refreshes ``docs/performance.md`` (keeping what follows its
``report.KEPT_MARKER`` line) and
``docs/figures/bench_scaling.png``.
The runs and the statistics are the package ``qf_bench``; this script
parses the arguments and prints. ``--quick`` is one layout, the paper's seven
quadcopters and a few seconds of flight, for checking the suite itself. Exit
codes: 0 written, 2 bad arguments, 130 interrupted.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

from qf_bench import report, suite

ROOT = Path(__file__).resolve().parents[1]


def sizes(text: str) -> tuple[int, ...]:
    """A comma-separated list of fleet sizes >= 1."""
    try:
        values = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected sizes like 7,14,28, found {text!r}") from None
    if not values or min(values) < 1:
        raise argparse.ArgumentTypeError(f"expected sizes >= 1, found {text!r}")
    return values


def layouts(text: str) -> tuple[str, ...]:
    """A comma-separated list of layouts of ``run_mission.py --layout``."""
    values = tuple(v.strip() for v in text.split(",") if v.strip())
    bad = [v for v in values if v not in suite.LAYOUTS]
    if not values or bad:
        raise argparse.ArgumentTypeError(
            f"expected layouts among {', '.join(suite.LAYOUTS)}, found {text!r}")
    return values


def seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, found {text!r}") from None
    if value < 3:
        raise argparse.ArgumentTypeError(f"expected at least 3 s, found {text!r}")
    return value


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="one layout, 7 quadcopters, a few seconds: checks the suite")
    parser.add_argument("--sizes", type=sizes,
                        help="wall-clock fleet sizes (default "
                             f"{','.join(map(str, suite.WALL_SIZES))})")
    parser.add_argument("--lockstep-sizes", type=sizes,
                        help="lockstep fleet sizes (default "
                             f"{','.join(map(str, suite.LOCKSTEP_SIZES))})")
    parser.add_argument("--layouts", type=layouts,
                        help="layouts, the first is the reference "
                             f"(default {','.join(suite.LAYOUTS)})")
    parser.add_argument("--duration", type=seconds, help="seconds of flight per fleet run "
                        f"(default {suite.Options.duration:g}; the reference run flies "
                        f"{suite.Options.reference_duration:g})")
    parser.add_argument("--lockstep-duration", type=seconds,
                        help="seconds of simulated flight per lockstep run (default "
                             f"{suite.Options.lockstep_duration:g}, --quick "
                             f"{suite.quick_options().lockstep_duration:g})")
    parser.add_argument("--budget", type=seconds,
                        help="seconds the suite aims at; later runs are skipped and say so "
                             f"(default {suite.Options.budget:g})")
    parser.add_argument("--out", type=Path, default=Path("bench.json"), help="result file")
    parser.add_argument("--no-docs", action="store_true",
                        help="do not rewrite docs/performance.md and its figure")
    parser.add_argument("--keep-bags", action="store_true",
                        help="keep the runs' bags (their folder is printed)")
    return parser.parse_args(argv)


def options(args: argparse.Namespace) -> suite.Options:
    base = suite.quick_options(args.layouts) if args.quick else suite.Options()
    given = {name: getattr(args, name)
             for name in ("layouts", "sizes", "lockstep_sizes", "budget", "duration",
                          "lockstep_duration")}
    changes: dict[str, object] = {k: v for k, v in given.items() if v}
    changes["keep_bags"] = args.keep_bags
    if args.duration and args.quick:
        changes["reference_duration"] = args.duration
    return dataclasses.replace(base, **changes)  # type: ignore[arg-type]


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    chosen = options(args)
    started = time.monotonic()

    def say(line: str) -> None:
        print(f"[bench {time.monotonic() - started:6.0f} s] {line}", file=sys.stderr, flush=True)

    (ROOT / "bags").mkdir(exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=".bench-", dir=ROOT / "bags"))
    if chosen.keep_bags:
        say(f"bags go to {work / 'bags'}")
    try:
        result = suite.run_suite(ROOT, chosen, work, say)
    except KeyboardInterrupt:  # the runs' nodes got the same SIGINT and stop on their own
        print("bench: interrupted; nothing written", file=sys.stderr)
        shutil.rmtree(work, ignore_errors=True)
        return 130
    result["seconds"] = time.monotonic() - started
    args.out.write_text(json.dumps(result, indent=1, default=float) + "\n")
    print(report.render_text(result))
    print(f"\nqf bench: wrote {args.out} in {result['seconds']:.0f} s")
    if not args.no_docs:
        for path in report.write_docs(result, ROOT / "docs"):
            print(f"qf bench: wrote {path.relative_to(ROOT)}")
    if not chosen.keep_bags:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
