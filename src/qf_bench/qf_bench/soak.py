"""What a soak measures of a run's processes: memory and file descriptors after warm-up.

A soak (``test/integration/test_soak.py``, ``missions/soak.yaml``) flies a looping
plan for a long stretch of sim time and samples the run's processes
(:class:`~.procs.RunProcesses`) as it goes, each sample tagged with the sim time
[s] it was taken at. Warm-up is everything up to ``warm_up_end`` (the soak: the end
of the first loop of every formation), when every process has imported, built its
nodes, discovered its peers and flown each leg once. Per process alive at the end
of warm-up, compared with its last warm-up sample:

* RSS growth ``(largest RSS after warm-up - RSS at the end of warm-up) / RSS at the
  end of warm-up``: a leak grows it with the hours, a steady process stays within
  the allocator's noise;
* the rate of that growth, the least-squares slope of RSS over sim time after
  warm-up [bytes per sim second]: what a short soak says of a long one (a writer
  that keeps an index entry per chunk grows with the length of the run);
* the open file descriptors (``/proc/PID/fd``): a steady process keeps the same
  count; every count seen after warm-up is kept.

Processes that start or end after warm-up (a respawn) are reported apart.

This module does not import rclpy.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from .procs import Snapshot


@dataclass(frozen=True)
class ProcessDrift:
    """Memory and descriptors of one process after warm-up against the end of warm-up.

    :ivar pid: the process.
    :ivar name: its command line.
    :ivar rss_warm_bytes: resident set at the last warm-up sample [bytes].
    :ivar rss_peak_bytes: largest resident set after warm-up [bytes].
    :ivar fds_warm: open file descriptors at the last warm-up sample.
    :ivar fds_after: every count of open file descriptors seen after warm-up, sorted.
    :ivar samples: samples of the process after warm-up.
    :ivar rss_slope: least-squares slope of its RSS over sim time after warm-up
        [bytes per sim second]; 0 with fewer than two samples.
    """

    pid: int
    name: str
    rss_warm_bytes: int
    rss_peak_bytes: int
    fds_warm: int
    fds_after: tuple[int, ...]
    samples: int
    rss_slope: float = 0.0

    @property
    def rss_growth(self) -> float:
        """``(rss_peak_bytes - rss_warm_bytes) / rss_warm_bytes`` [1]; 0 without growth."""
        return (self.rss_peak_bytes - self.rss_warm_bytes) / self.rss_warm_bytes

    @property
    def fds_constant(self) -> bool:
        """The descriptor count after warm-up never differs from the warm-up's last."""
        return self.fds_after == (self.fds_warm,)

    def projected_growth(self, sim_seconds: float) -> float:
        """The growth [1] after ``sim_seconds`` of sim time past warm-up at :attr:`rss_slope`."""
        return self.rss_slope * sim_seconds / self.rss_warm_bytes

    def describe(self) -> str:
        """One line: pid, RSS from and to, growth and its rate, descriptors, the command."""
        return (f"pid {self.pid}: RSS {self.rss_warm_bytes / 2**20:.1f} -> "
                f"{self.rss_peak_bytes / 2**20:.1f} MiB ({100 * self.rss_growth:+.2f} %, "
                f"{self.rss_slope * 3600 / 2**20:+.2f} MiB per sim hour), "
                f"fds {self.fds_warm} -> {list(self.fds_after)}, {self.samples} samples: "
                f"{self.name[:100]}")


@dataclass(frozen=True)
class SoakResources:
    """The run's processes over a soak.

    :ivar drifts: per process alive at the end of warm-up, by pid.
    :ivar started_after: pids first seen after warm-up.
    :ivar ended_after: pids alive at the end of warm-up and missing from the last sample.
    """

    drifts: tuple[ProcessDrift, ...]
    started_after: tuple[int, ...]
    ended_after: tuple[int, ...]


def soak_resources(samples: Sequence[tuple[float, Snapshot]], warm_up_end: float,
                   names: Mapping[int, str]) -> SoakResources:
    """Compare every sample after ``warm_up_end`` with the last one before it.

    :param samples: (sim time [s], snapshot) in the order they were taken.
    :param warm_up_end: sim time at which warm-up ends [s].
    :param names: pid -> command line (:attr:`~.procs.RunProcesses.names`).
    :raises ValueError: no sample before, or none after, ``warm_up_end``.
    """
    warm = [snap for sim, snap in samples if sim <= warm_up_end]
    after = [snap for sim, snap in samples if sim > warm_up_end]
    if not warm or not after:
        raise ValueError(f"soak: expected samples before and after the warm-up's end at "
                         f"{warm_up_end:g} s of sim time, found {len(warm)} before and "
                         f"{len(after)} after")
    last = warm[-1]
    drifts = []
    for pid in sorted(pid for pid, rss in last.rss_bytes.items() if rss > 0):
        timed = [(sim, snap.rss_bytes[pid]) for sim, snap in samples
                 if sim > warm_up_end and snap.rss_bytes.get(pid)]
        rss = [value for _, value in timed]
        fds = sorted({snap.fds[pid] for snap in after if pid in snap.fds})
        drifts.append(ProcessDrift(pid, names.get(pid, ""), last.rss_bytes[pid],
                                   max(rss, default=last.rss_bytes[pid]),
                                   last.fds.get(pid, 0), tuple(fds), len(rss), _slope(timed)))
    seen_after = {pid for snap in after for pid in snap.rss_bytes}
    return SoakResources(tuple(drifts), tuple(sorted(seen_after - set(last.rss_bytes))),
                         tuple(sorted(set(last.rss_bytes) - set(after[-1].rss_bytes))))


def _slope(points: Sequence[tuple[float, int]]) -> float:
    """Least-squares slope of (x, y) points [y per x]; 0 with fewer than two distinct x."""
    if len({x for x, _ in points}) < 2:
        return 0.0
    n = len(points)
    mean_x = sum(x for x, _ in points) / n
    mean_y = sum(y for _, y in points) / n
    return (sum((x - mean_x) * (y - mean_y) for x, y in points)
            / sum((x - mean_x) ** 2 for x, _ in points))
