#!/usr/bin/env python3
"""Command latency, discovery and failover times across network hosts against one host.

    python tools/bench_multihost.py [--mission missions/test_failover_short.yaml]
        [--hosts per-formation|per-quadcopter] [--duration S] [--bag-dir DIR] [--out FILE]

Flies the mission twice with ``run_multihost.py`` on the wall clock
(``--layout per-formation``: few processes, so start-up stays short), one run
after the other: every node on one host (``--hosts single``), then on several
hosts. It prints the figures of :mod:`qf_bench.multihost` with the
ratio several / one and writes them as JSON to ``--out``. Needs root (exit 2
without). The machine's load changes the absolute figures; the ratios are of
runs made minutes apart under the same load.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from qf_bench.multihost import as_json, measure, table
from qf_bringup.multihost import netns

ROOT = Path(__file__).resolve().parents[1]


def fly(mission: Path, hosts: str, duration: float, bag_dir: Path) -> Path:
    before = set(bag_dir.glob("*/summary.json")) if bag_dir.exists() else set()
    subprocess.run([sys.executable, str(ROOT / "tools" / "run_multihost.py"), "--mission",
                    str(mission), "--hosts", hosts, "--layout", "per-formation", "--clock",
                    "wall", "--duration", str(duration), "--bag-dir", str(bag_dir), "--quiet"],
                   check=False)
    new = sorted(set(bag_dir.glob("*/summary.json")) - before)
    if not new:
        raise SystemExit(f"bench_multihost: the {hosts} run wrote no summary")
    return new[-1].parent


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--mission", type=Path, default=ROOT / "missions" /
                        "test_failover_short.yaml")
    parser.add_argument("--hosts", choices=("per-formation", "per-quadcopter"),
                        default="per-formation")
    parser.add_argument("--duration", type=float, default=40.0, help="mission time [s]")
    parser.add_argument("--bag-dir", type=Path, default=Path("/tmp/qf-bench-multihost"))
    parser.add_argument("--out", type=Path, help="write the figures as JSON here")
    args = parser.parse_args(argv)
    refused = netns.permitted()
    if refused is not None:
        print(f"bench_multihost: {refused}", file=sys.stderr)
        return 2
    one = measure(fly(args.mission, "single", args.duration, args.bag_dir))
    several = measure(fly(args.mission, args.hosts, args.duration, args.bag_dir))
    print(table(one, several))
    if args.out is not None:
        args.out.write_text(as_json(one, several))
    return 0


if __name__ == "__main__":
    sys.exit(main())
