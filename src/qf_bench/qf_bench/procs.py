"""CPU and memory of one run's processes, sampled with psutil (Linux: ``/proc``).

A run's processes are those whose environment holds its ``ROS_DOMAIN_ID`` and
that descend from the process the benchmark started (another developer's run
on the same domain is not counted). CPU is user + system time
(``Process.cpu_times``, from ``/proc/PID/stat``), memory the resident set
(``memory_info().rss``, from ``/proc/PID/statm``), open file descriptors the
entries of ``/proc/PID/fd`` (``num_fds``), the name the command line. psutil reads
the same files as the hand-written reader it replaced, so the figures and their
units are the same; it also leaves out a process older than the run's root (a pid
reused below a parent that died). One sample costs less than that reader's
(``python -m qf_bench.libraries procs``).
"""

from __future__ import annotations

import contextlib
import os
import platform
import time
from dataclasses import dataclass, field

import psutil


@dataclass(frozen=True)
class Snapshot:
    """One look at the run's processes.

    :ivar time: when [s, ``time.time()``].
    :ivar cpu_s: pid -> user + system CPU time so far [s].
    :ivar rss_bytes: pid -> resident set [bytes].
    :ivar fds: pid -> open file descriptors (left out for a process gone while it was
        read).
    """

    time: float
    cpu_s: dict[int, float]
    rss_bytes: dict[int, int]
    fds: dict[int, int] = field(default_factory=dict)


def domains_in_use() -> set[int]:
    """ROS_DOMAIN_IDs in the environment of the processes this user can read."""
    found: set[int] = set()
    for process in psutil.process_iter():
        try:
            domain = process.environ().get("ROS_DOMAIN_ID", "")
        except psutil.Error:
            continue
        if domain.isdigit():
            found.add(int(domain))
    return found


@dataclass
class RunProcesses:
    """Samples the processes of one run: ``ROS_DOMAIN_ID`` = ``domain``, below ``root``.

    :param domain: the run's ``ROS_DOMAIN_ID``.
    :param root: pid of the process the benchmark started for the run.
    """

    domain: int
    root: int
    snapshots: list[Snapshot] = field(default_factory=list)
    names: dict[int, str] = field(default_factory=dict)
    """pid -> command line, read when the process is first seen."""
    _root: psutil.Process | None = None
    _match: dict[int, bool] = field(default_factory=dict)

    def _in_domain(self, process: psutil.Process) -> bool:
        if process.pid not in self._match:
            environ = process.environ()
            self._match[process.pid] = environ.get("ROS_DOMAIN_ID") == str(self.domain)
        return self._match[process.pid]

    def _tree(self) -> list[psutil.Process]:
        """The root and its descendants now; [] once the root is gone."""
        try:
            if self._root is None:  # kept, so that a reused pid is not taken for the root
                self._root = psutil.Process(self.root)
            return [self._root, *self._root.children(recursive=True)]
        except psutil.NoSuchProcess:
            return []

    def sample(self) -> Snapshot:
        """Take one snapshot and keep it.

        A process gone while it is read is left out; a zombie keeps its CPU time, with an
        RSS of 0 and no open descriptors, as ``/proc`` has them.
        """
        cpu: dict[int, float] = {}
        rss: dict[int, int] = {}
        fds: dict[int, int] = {}
        for process in self._tree():
            pid = process.pid
            try:
                with process.oneshot():  # one read of /proc/PID/stat
                    if not self._in_domain(process):
                        continue
                    times, resident = process.cpu_times(), process.memory_info().rss
            except psutil.Error:  # gone, or not ours to read
                continue
            cpu[pid], rss[pid] = times.user + times.system, resident
            with contextlib.suppress(psutil.Error):  # gone since, or a zombie: no command line
                fds[pid] = process.num_fds()
                if pid not in self.names:
                    self.names[pid] = " ".join(process.cmdline())
        snap = Snapshot(time.time(), cpu, rss, fds)
        self.snapshots.append(snap)
        return snap


def usage(snapshots: list[Snapshot], start: float, end: float) -> tuple[float, int, int]:
    """(CPU seconds, peak total RSS [bytes], processes) between ``start`` and ``end`` [s].

    CPU of a process is its last sample in the window minus its first (its
    whole count when it first appears inside the window); RSS is the largest
    sum over one snapshot.
    """
    inside = [s for s in snapshots if start <= s.time <= end]
    if not inside:
        return float("nan"), 0, 0
    last: dict[int, float] = {}
    for snap in inside:
        last.update(snap.cpu_s)
    before = inside[0].cpu_s
    cpu_s = sum(last[pid] - before.get(pid, 0.0) for pid in last)
    peak = max(sum(s.rss_bytes.values()) for s in inside)
    return cpu_s, peak, max(len(s.cpu_s) for s in inside)


def machine_line() -> str:
    """``cpu: MODEL; cores: N; python X.Y.Z; load L``: what a micro-benchmark ran on."""
    with open("/proc/cpuinfo", encoding="utf-8") as cpuinfo:
        cpu = next((line.split(":", 1)[1].strip() for line in cpuinfo
                    if line.startswith("model name")), "?")
    return (f"cpu: {cpu}; cores: {os.cpu_count()}; python {platform.python_version()}; "
            f"load {os.getloadavg()[0]:.2f}")
