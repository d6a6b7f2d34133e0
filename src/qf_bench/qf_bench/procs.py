"""CPU and memory of one run's processes, sampled from ``/proc`` (Linux).

A run's processes are those whose environment holds its ``ROS_DOMAIN_ID`` and
that descend from the process the benchmark started (another developer's run
on the same domain is not counted). CPU is user + system time from
``/proc/PID/stat``, memory the resident set from ``/proc/PID/statm``, open file
descriptors the entries of ``/proc/PID/fd``, the name the command line.
"""

from __future__ import annotations

import contextlib
import os
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path

PROC = Path("/proc")
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")
PAGE_BYTES = os.sysconf("SC_PAGE_SIZE")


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


def _stat(pid: int) -> tuple[int, float] | None:
    """(parent pid, CPU seconds) of ``pid``, None when it is gone."""
    try:
        text = (PROC / str(pid) / "stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()  # the name may hold spaces
    return int(fields[1]), (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


def _rss(pid: int) -> int:
    try:
        return int((PROC / str(pid) / "statm").read_text().split()[1]) * PAGE_BYTES
    except (OSError, IndexError, ValueError):
        return 0


def _fds(pid: int) -> int | None:
    try:
        return len(os.listdir(PROC / str(pid) / "fd"))
    except OSError:
        return None


def _name(pid: int) -> str:
    """The command line of ``pid``, its arguments joined by spaces ('' when gone)."""
    try:
        return (PROC / str(pid) / "cmdline").read_bytes().replace(b"\0", b" ").decode().strip()
    except OSError:
        return ""


def domains_in_use() -> set[int]:
    """ROS_DOMAIN_IDs in the environment of the processes this user can read."""
    found: set[int] = set()
    for entry in PROC.iterdir():
        if not entry.name.isdigit():
            continue
        try:
            environ = (entry / "environ").read_bytes()
        except OSError:
            continue
        for item in environ.split(b"\0"):
            if item.startswith(b"ROS_DOMAIN_ID="):
                with contextlib.suppress(ValueError):
                    found.add(int(item.split(b"=", 1)[1]))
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
    _match: dict[int, bool] = field(default_factory=dict)

    def _in_domain(self, pid: int) -> bool:
        if pid not in self._match:
            try:
                environ = (PROC / str(pid) / "environ").read_bytes().split(b"\0")
            except OSError:
                return False
            self._match[pid] = f"ROS_DOMAIN_ID={self.domain}".encode() in environ
        return self._match[pid]

    def sample(self) -> Snapshot:
        """Take one snapshot and keep it."""
        parents: dict[int, int] = {}
        cpu: dict[int, float] = {}
        for entry in PROC.iterdir():
            if entry.name.isdigit() and (stat := _stat(int(entry.name))) is not None:
                parents[int(entry.name)], cpu[int(entry.name)] = stat
        members = [pid for pid in cpu if self._descends(pid, parents) and self._in_domain(pid)]
        fds = {p: n for p in members if (n := _fds(p)) is not None}
        snap = Snapshot(time.time(), {p: cpu[p] for p in members},
                        {p: _rss(p) for p in members}, fds)
        for pid in members:
            if pid not in self.names:
                self.names[pid] = _name(pid)
        self.snapshots.append(snap)
        return snap

    def _descends(self, pid: int, parents: dict[int, int]) -> bool:
        seen = 0
        while pid > 1 and seen < 64:
            if pid == self.root:
                return True
            pid, seen = parents.get(pid, 0), seen + 1
        return False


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
