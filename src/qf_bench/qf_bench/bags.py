"""A run's bag read into the benchmark's statistics (:mod:`.stats`).

Only header stamps and the uplink's ``station`` and ``seq`` are read, column by
column (:mod:`qf_bag.columns`); the receive time of a message is the
recorder's, which stands in for the plant's receive time of a control. A message
that cannot be decoded is left out and counted per kind (:attr:`KindCounts.skipped`)
and per topic (:attr:`BagStats.skipped`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from qf_bag.columns import SkippedMessages, TopicColumns, read_columns

from . import stats

QUAD_TOPIC = re.compile(r"^/formation(\d+)/quad(\d+)/(odom|control|uplink)$")
STAMP_FIELDS = ("header.stamp.sec", "header.stamp.nanosec")
UPLINK_FIELDS = ("station", "seq")
CONTROL_PERIOD = 0.01  # [s]: the agents' control timer (100 Hz)


@dataclass(frozen=True)
class KindCounts:
    """Messages of one topic kind, published against recorded.

    :ivar kind: ``uplink``, ``odom``, ``control``.
    :ivar published: published count (exact, or expected from the stamps' periods).
    :ivar recorded: recorded count, over the same span.
    :ivar exact: True when ``published`` is known exactly (sequence numbers).
    :ivar skipped: recorded messages that could not be decoded, not in ``recorded``.
    """

    kind: str
    published: int
    recorded: int
    exact: bool
    skipped: int = 0

    @property
    def recorded_pct(self) -> float:
        return 100.0 * self.recorded / self.published if self.published else float("nan")


@dataclass
class BagStats:
    """What the benchmark takes from one bag.

    :ivar control: control periods of every agent, pooled, inside the window.
    :ivar latency_ns: control-path latencies of every agent inside the window [ns].
    :ivar kinds: published against recorded, per topic kind (whole bag).
    :ivar megabytes: size of the bag's files [MB].
    :ivar span_s: receive time from the first to the last odometry [s].
    :ivar quads: quadcopters with odometry in the bag.
    :ivar window_ns: the control window the periods and latencies are taken from [ns].
    :ivar skipped: messages read that could not be decoded, per topic (left out).
    """

    control: stats.PeriodStats
    latency_ns: stats.IntArray
    kinds: list[KindCounts] = field(default_factory=list)
    megabytes: float = 0.0
    span_s: float = 0.0
    quads: int = 0
    window_ns: tuple[int, int] = (0, 0)
    skipped: SkippedMessages = field(default_factory=SkippedMessages)


def _stamps(columns: TopicColumns) -> stats.IntArray:
    sec = columns.fields["header.stamp.sec"].astype(np.int64)
    nsec = columns.fields["header.stamp.nanosec"].astype(np.int64)
    return np.asarray(sec * 1_000_000_000 + nsec, dtype=np.int64)


def _select(topic: str, msgtype: str) -> tuple[str, ...]:
    match = QUAD_TOPIC.match(topic)
    if match is None:
        return ()
    return UPLINK_FIELDS if match.group(3) == "uplink" else STAMP_FIELDS


def bag_megabytes(bag: Path) -> float:
    """Size of the files in the bag folder [MB = 1e6 bytes]."""
    return sum(p.stat().st_size for p in bag.iterdir() if p.is_file()) / 1e6


def read_bag(bag: Path, window_ns: tuple[int, int] | None = None,
             period_s: float = CONTROL_PERIOD) -> BagStats:
    """Control periods, latency and recorder counts of the run in ``bag``.

    :param bag: the run's bag folder.
    :param window_ns: (start, end) of the flight [ns since the epoch]; control
        stamps outside it are left out of the periods and the latency. None:
        from the latest first control stamp of any agent to the earliest last one
        (so start-up and shutdown of single nodes do not count); a window given
        is narrowed to that too.
    :param period_s: nominal control period [s].
    """
    data = read_columns(bag, _select)
    odom: dict[str, stats.IntArray] = {}
    control: dict[str, tuple[stats.IntArray, stats.IntArray]] = {}
    uplink_published = uplink_recorded = 0
    for topic, columns in data.columns.items():
        match = QUAD_TOPIC.match(topic)
        assert match is not None
        quad, kind = f"{match.group(1)}/{match.group(2)}", match.group(3)
        if kind == "odom":
            odom[quad] = _stamps(columns)
        elif kind == "control":
            control[quad] = (_stamps(columns), np.asarray(columns.timestamp_ns, dtype=np.int64))
        else:
            stations = columns.fields["station"]
            seqs = columns.fields["seq"].astype(np.int64)
            for station in sorted(set(stations.tolist())):
                published, recorded = stats.sequence_counts(seqs[stations == station])
                uplink_published += published
                uplink_recorded += recorded
    start, end = window_ns if window_ns is not None else (0, np.iinfo(np.int64).max)
    firsts = [int(s.min()) for s, _ in control.values() if len(s)]
    lasts = [int(s.max()) for s, _ in control.values() if len(s)]
    if firsts:  # every agent publishing: single nodes starting or stopping do not count
        start, end = max(start, *firsts), min(end, *lasts)
    else:
        start, end = 0, 0
    streams, latencies = [], []
    for quad, (stamps, received) in control.items():
        inside = (stamps >= start) & (stamps <= end)
        streams.append(stamps[inside])
        if quad in odom:
            latencies.append(stats.pair_latency(odom[quad], stamps[inside], received[inside]))
    skipped = {kind: sum(n for topic, n in data.skipped.counts.items()
                         if topic.endswith(f"/{kind}")) for kind in ("uplink", "odom", "control")}
    kinds = [KindCounts("uplink", uplink_published, uplink_recorded, True, skipped["uplink"])]
    for kind, series in (("odom", list(odom.values())),
                         ("control", [s for s, _ in control.values()])):
        pooled = stats.pooled_period_stats(series, period_s)
        kinds.append(KindCounts(kind, pooled.periods + len(series), pooled.samples, False,
                                skipped[kind]))
    receive = [c.timestamp_ns for t, c in data.columns.items() if t.endswith("/odom") and len(c)]
    span = (max(int(r.max()) for r in receive) - min(int(r.min()) for r in receive)) * 1e-9 \
        if receive else 0.0
    return BagStats(
        control=stats.pooled_period_stats(streams, period_s),
        latency_ns=np.concatenate(latencies) if latencies else np.zeros(0, dtype=np.int64),
        kinds=kinds, megabytes=bag_megabytes(bag), span_s=span, quads=len(odom),
        window_ns=(start, end), skipped=data.skipped)
