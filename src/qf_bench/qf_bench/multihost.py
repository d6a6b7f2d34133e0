"""Figures of a run across network hosts against one host (``tools/bench_multihost.py``).

From each run's bag and ``summary.json``:

* command latency: the recorder's receive time of every uplink command minus its
  stamp [ms], p50 and p99. The recorder is on the ground host, so across hosts
  every command crosses the bridge once, as it does on its way to an agent;
* discovery: wall time from the start of the processes until every agent and
  station reported (``multihost.graph_up_after_s``) [s];
* failover: :attr:`~qf_analysis.failover.SourceSwitch.delay` of the agents'
  switches to another station (takeover, hand-back) and to a relay [s], median
  and largest.

Both runs are made by ``run_multihost.py`` (``--hosts single`` is every node in
one namespace), so the transport (UDP) and the DDS settings are the same and
only the hosts differ. The ratios are several hosts over one host.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from qf_analysis.loading import load_run
from qf_analysis.metrics import all_switches
from qf_bag.columns import read_columns

from . import stats

UPLINK = re.compile(r"^/formation\d+/quad\d+/uplink$")


@dataclass(frozen=True)
class HostFigures:
    """The figures of one run (see the module docstring); NaN when not measured."""

    hosts: str
    latency_p50_ms: float
    latency_p99_ms: float
    commands: int
    discovery_s: float
    station_switch_median_s: float
    station_switch_max_s: float
    station_switches: int
    relay_switch_median_s: float
    relay_switches: int


def uplink_latency_ns(bag: Path) -> stats.IntArray:
    """Receive time minus stamp of every recorded uplink command [ns]."""
    data = read_columns(bag, lambda topic, _: (
        ("header.stamp.sec", "header.stamp.nanosec") if UPLINK.match(topic) else ()))
    out = []
    for columns in data.columns.values():
        stamp = (columns.fields["header.stamp.sec"].astype(np.int64) * 1_000_000_000
                 + columns.fields["header.stamp.nanosec"].astype(np.int64))
        out.append(np.asarray(columns.timestamp_ns, dtype=np.int64) - stamp)
    return np.concatenate(out) if out else np.zeros(0, dtype=np.int64)


def _median_max(values: list[float]) -> tuple[float, float]:
    finite = [v for v in values if math.isfinite(v)]
    return (float(np.median(finite)), max(finite)) if finite else (math.nan, math.nan)


def measure(bag: Path) -> HostFigures:
    """The figures of the run in ``bag`` (its ``summary.json`` from run_multihost.py)."""
    summary = json.loads((bag / "summary.json").read_text())["multihost"]
    latency = uplink_latency_ns(bag)
    p50, p99 = stats.percentiles_ms(latency)
    switches = [s for s in all_switches(load_run(bag)) if s.kind == "failover"]
    station = [s.delay for s in switches
               if s.from_station and s.to_station and s.from_station != s.to_station]
    relay = [s.delay for s in switches if s.to_source.startswith("relay:")]
    station_median, station_max = _median_max(station)
    relay_median, _ = _median_max(relay)
    up = summary.get("graph_up_after_s")
    return HostFigures(summary["hosts"], p50, p99, len(latency),
                       math.nan if up is None else float(up), station_median, station_max,
                       len(station), relay_median, len(relay))


ROWS = (("command latency p50 [ms]", "latency_p50_ms"),
        ("command latency p99 [ms]", "latency_p99_ms"),
        ("discovery, graph up [s]", "discovery_s"),
        ("station switch, median [s]", "station_switch_median_s"),
        ("station switch, largest [s]", "station_switch_max_s"),
        ("relay switch, median [s]", "relay_switch_median_s"))


def table(one: HostFigures, several: HostFigures) -> str:
    """The figures side by side, with the ratio several / one."""
    lines = [f"{'figure':<30} {'one host':>10} {several.hosts:>15} {'ratio':>7}"]
    for label, name in ROWS:
        a, b = getattr(one, name), getattr(several, name)
        lines.append(f"{label:<30} {a:>10.3f} {b:>15.3f} {stats.ratio(b, a):>7.2f}")
    counts = [f"{f.commands}, {f.station_switches}/{f.relay_switches}" for f in (one, several)]
    lines.append(f"{'commands, station/relay switches':<30} {counts[0]:>10} {counts[1]:>15}")
    return "\n".join(lines)


def as_json(one: HostFigures, several: HostFigures) -> str:
    return json.dumps({"one_host": asdict(one), "several_hosts": asdict(several),
                       "ratios": {name: stats.ratio(getattr(several, name), getattr(one, name))
                                  for _, name in ROWS}}, indent=2, default=float)
