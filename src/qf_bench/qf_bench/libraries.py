"""What a library costs against the code we wrote by hand for the same job.

``python -m qf_bench.libraries procs [--processes N] [--samples S]``: one sample of a
run's processes (:meth:`.procs.RunProcesses.sample`, psutil) against the ``/proc``
reader it replaced (:class:`ProcReader`, kept here only to be measured). The run is
stood in for by a tree of N + 1 Python processes, each holding 64 open descriptors,
in ``ROS_DOMAIN_ID`` :data:`DOMAIN`. It first checks that both see the same
processes, RSS, descriptors and CPU times (to one clock tick), then times S samples
of each, in alternated blocks, and prints the median and the best [ms].

``python -m qf_bench.libraries netns [--hosts N] [--rounds R]`` (root, and pyroute2,
which qf does not pin: ``pip install pyroute2==0.9.7``): the network of a multi-host
run with N hosts built, one host's link pulled and plugged, and torn down, with the
``ip`` commands of :mod:`qf_bringup.multihost.netns` (:func:`ip_commands`; the
bench may not import the bring-up, a unit test checks the two agree) and with
pyroute2's netlink calls; R rounds, alternated. The measuring process first imports
rclpy, numpy and scipy, as ``run_multihost.py`` has when it builds its network
(pyroute2 forks it). It also prints how long ``import pyroute2`` takes in a fresh
interpreter. Namespaces are named ``qfp-<pid>-...``.

The machine's load changes the figures: run them on a quiet machine. Speed is only
printed, never asserted.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import importlib
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .procs import RunProcesses, Snapshot, machine_line

DOMAIN = 102
"""The stand-in run's ``ROS_DOMAIN_ID``: beyond the 1..101 that runs take."""
PREFIX = "qfp"
"""The measured namespaces are ``qfp-<pid>-net`` and ``qfp-<pid>-h<k>``."""
SUBNET = "10.77.0"
INTERFACE = "eth0"
NETNS_DIR = Path("/var/run/netns")

PROC = Path("/proc")
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")
PAGE_BYTES = os.sysconf("SC_PAGE_SIZE")


@dataclass
class ProcReader:
    """The hand-written ``/proc`` reader that :class:`.procs.RunProcesses` replaced.

    Every sample reads ``/proc/PID/stat`` of every process (parent and CPU), keeps
    the descendants of ``root`` whose environment holds ``ROS_DOMAIN_ID`` =
    ``domain``, then reads their ``statm`` and ``fd``.
    """

    domain: int
    root: int
    names: dict[int, str] = field(default_factory=dict)
    _match: dict[int, bool] = field(default_factory=dict)

    def sample(self) -> Snapshot:
        parents: dict[int, int] = {}
        cpu: dict[int, float] = {}
        for entry in PROC.iterdir():
            if not entry.name.isdigit():
                continue
            with contextlib.suppress(OSError):
                text = (entry / "stat").read_text()
                fields = text[text.rindex(")") + 2:].split()  # the name may hold spaces
                pid = int(entry.name)
                parents[pid] = int(fields[1])
                cpu[pid] = (int(fields[11]) + int(fields[12])) / CLOCK_TICKS
        members = [pid for pid in cpu if self._descends(pid, parents) and self._in_domain(pid)]
        rss, fds = {}, {}
        for pid in members:
            try:
                rss[pid] = int((PROC / str(pid) / "statm").read_text().split()[1]) * PAGE_BYTES
            except (OSError, IndexError, ValueError):
                rss[pid] = 0
            with contextlib.suppress(OSError):
                fds[pid] = len(os.listdir(PROC / str(pid) / "fd"))
            if pid not in self.names:
                with contextlib.suppress(OSError):
                    self.names[pid] = ((PROC / str(pid) / "cmdline").read_bytes()
                                       .replace(b"\0", b" ").decode().strip())
        return Snapshot(time.time(), {p: cpu[p] for p in members}, rss, fds)

    def _in_domain(self, pid: int) -> bool:
        if pid not in self._match:
            try:
                environ = (PROC / str(pid) / "environ").read_bytes().split(b"\0")
            except OSError:
                return False
            self._match[pid] = f"ROS_DOMAIN_ID={self.domain}".encode() in environ
        return self._match[pid]

    def _descends(self, pid: int, parents: dict[int, int]) -> bool:
        seen = 0
        while pid > 1 and seen < 64:
            if pid == self.root:
                return True
            pid, seen = parents.get(pid, 0), seen + 1
        return False


_TREE = """import subprocess, sys
child = [sys.executable, '-c', 'import sys\\nfiles = [open("/dev/null") for _ in range(64)]\\n'
         'print(flush=True)\\nsys.stdin.read()']
kids = [subprocess.Popen(child, stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        for _ in range(int(sys.argv[1]))]
for kid in kids:
    kid.stdout.readline()
print('ready', flush=True)
sys.stdin.read()
for kid in kids:
    kid.communicate(b'')
"""
"""The stand-in run: a root that starts N children, says ``ready`` once each has opened
its descriptors, and ends them all when its standard input closes."""


def _timed(sample: Callable[[], Snapshot], count: int) -> list[float]:
    """The wall time of each of ``count`` calls of ``sample`` [s]."""
    taken = []
    for _ in range(count):
        began = time.perf_counter()
        sample()
        taken.append(time.perf_counter() - began)
    return taken


def measure_procs(processes: int, samples: int, blocks: int = 4) -> int:
    """Print the cost of one sample both ways; 1 when they disagree, else 0."""
    root = subprocess.Popen([sys.executable, "-c", _TREE, str(processes)], text=True,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            env=dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN)))
    assert root.stdin is not None and root.stdout is not None
    try:
        if root.stdout.readline() != "ready\n":
            raise SystemExit("libraries procs: the stand-in run did not start")
        hand, psutil_way = ProcReader(DOMAIN, root.pid), RunProcesses(DOMAIN, root.pid)
        one, two = hand.sample(), psutil_way.sample()
        same = (one.rss_bytes == two.rss_bytes and one.fds == two.fds
                and one.cpu_s.keys() == two.cpu_s.keys() and hand.names == psutil_way.names
                and all(abs(one.cpu_s[p] - two.cpu_s[p]) <= 1 / CLOCK_TICKS for p in one.cpu_s))
        taken: dict[str, list[float]] = {"/proc by hand": [], "psutil": []}
        ways = [("/proc by hand", hand.sample), ("psutil", psutil_way.sample)]
        for block in range(blocks):
            for name, sample in ways if block % 2 == 0 else ways[::-1]:
                taken[name] += _timed(sample, max(1, samples // blocks))
            psutil_way.snapshots.clear()
    finally:
        root.communicate("", timeout=30)
    print(f"{machine_line()}; {len(one.cpu_s)} processes of the run, "
          f"{len(list(PROC.glob('[0-9]*')))} on the machine")
    print(f"same processes, RSS, descriptors, names and CPU (to 1 tick): {same}")
    for name, values in taken.items():
        print(f"{name:14s} one sample: median {1e3 * statistics.median(values):6.2f} ms, "
              f"best {1e3 * min(values):6.2f} ms ({len(values)} samples)")
    return 0 if same else 1


@dataclass(frozen=True)
class Layout:
    """The namespaces of a measured network: its bridge and (namespace, address) per host."""

    bridge: str
    hosts: tuple[tuple[str, str], ...]

    @classmethod
    def of(cls, count: int) -> Layout:
        base = f"{PREFIX}-{os.getpid()}"
        return cls(f"{base}-net",
                   tuple((f"{base}-h{k}", f"{SUBNET}.{k + 2}") for k in range(count)))

    def made(self) -> list[str]:
        """Its namespaces that exist now (all of them, unless a set-up failed)."""
        names = (self.bridge, *(netns for netns, _ in self.hosts))
        return [netns for netns in names if (NETNS_DIR / netns).exists()]


def ip_commands(bridge: str, hosts: tuple[tuple[str, str], ...]) -> list[tuple[str, ...]]:
    """The ``ip`` arguments that :meth:`qf_bringup.multihost.netns.Network.create` runs."""
    br = ("-n", bridge)
    commands: list[tuple[str, ...]] = [
        ("netns", "add", bridge), (*br, "link", "add", "br0", "type", "bridge"),
        (*br, "link", "set", "br0", "type", "bridge", "mcast_snooping", "0"),
        (*br, "link", "set", "br0", "up")]
    for k, (netns, address) in enumerate(hosts):
        hn = ("-n", netns)
        commands += [
            ("netns", "add", netns),
            (*br, "link", "add", f"p{k}", "type", "veth", "peer", "name", INTERFACE,
             "netns", netns),
            (*br, "link", "set", f"p{k}", "master", "br0", "up"),
            (*hn, "link", "set", "lo", "up"),
            (*hn, "addr", "add", f"{address}/24", "dev", INTERFACE),
            (*hn, "link", "set", INTERFACE, "up")]
    return commands


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True)


class _IpWay:
    def __init__(self, layout: Layout) -> None:
        self.layout = layout

    def create(self) -> None:
        for command in ip_commands(self.layout.bridge, self.layout.hosts):
            _ip(*command)

    def set_link(self, up: bool) -> None:
        _ip("-n", self.layout.hosts[0][0], "link", "set", INTERFACE, "up" if up else "down")

    def destroy(self) -> None:
        for netns in self.layout.made():
            _ip("netns", "del", netns)


class _Pyroute2Way:
    """The same network through netlink: each namespace is made by the fork that opens
    its socket (``flags`` O_CREAT | O_EXCL), the libc given so no fork looks it up."""

    def __init__(self, layout: Layout, pyroute2: Any) -> None:
        self.layout, self.pr = layout, pyroute2
        self.libc = ctypes.CDLL("libc.so.6", use_errno=True)

    def _open(self, netns: str, flags: int = 0) -> Any:
        return self.pr.IPRoute(netns=netns, flags=flags, libc=self.libc)

    def create(self) -> None:
        new = os.O_CREAT | os.O_EXCL
        with self._open(self.layout.bridge, new) as br:
            br.link("add", ifname="br0", kind="bridge", br_mcast_snooping=0, state="up")
            bridge = br.link_lookup(ifname="br0")[0]
            for k, (netns, address) in enumerate(self.layout.hosts):
                with self._open(netns, new) as hn:
                    br.link("add", ifname=f"p{k}", kind="veth", master=bridge, state="up",
                            peer={"ifname": INTERFACE, "net_ns_fd": netns})
                    hn.link("set", index=hn.link_lookup(ifname="lo")[0], state="up")
                    eth = hn.link_lookup(ifname=INTERFACE)[0]
                    hn.addr("add", index=eth, address=address, prefixlen=24)
                    hn.link("set", index=eth, state="up")

    def set_link(self, up: bool) -> None:
        with self._open(self.layout.hosts[0][0]) as hn:
            hn.link("set", index=hn.link_lookup(ifname=INTERFACE)[0],
                    state="up" if up else "down")

    def destroy(self) -> None:
        for netns in self.layout.made():
            self.pr.netns.remove(netns, libc=self.libc)


def _import_seconds() -> float:
    """Best of three: ``import pyroute2`` (IPRoute and netns) in a fresh interpreter [s]."""
    code = ("import time; t = time.perf_counter(); import pyroute2.iproute, pyroute2.netns; "
            "print(time.perf_counter() - t)")
    return min(float(subprocess.run([sys.executable, "-c", code], capture_output=True,
                                    text=True, check=True).stdout) for _ in range(3))


def measure_netns(hosts: int, rounds: int) -> int:
    """Print set-up, link fault and tear-down both ways; 2 when it cannot run here."""
    if os.geteuid() != 0:
        print("libraries netns: network namespaces need root", file=sys.stderr)
        return 2
    try:
        pyroute2 = importlib.import_module("pyroute2")
    except ImportError:
        print("libraries netns: needs pyroute2, which qf does not pin: "
              "pip install pyroute2==0.9.7", file=sys.stderr)
        return 2
    for name in ("numpy", "scipy.linalg", "rclpy"):  # what run_multihost.py has imported
        with contextlib.suppress(ImportError):
            importlib.import_module(name)
    layout = Layout.of(hosts)
    ways: list[tuple[str, _IpWay | _Pyroute2Way]] = [
        ("ip", _IpWay(layout)), ("pyroute2", _Pyroute2Way(layout, pyroute2))]
    taken: dict[str, tuple[list[float], list[float], list[float]]] = {
        name: ([], [], []) for name, _ in ways}
    for round_ in range(rounds):
        for name, way in ways if round_ % 2 == 0 else ways[::-1]:
            moments = [time.perf_counter()]
            try:
                way.create()
                moments.append(time.perf_counter())
                way.set_link(False)
                way.set_link(True)
                moments.append(time.perf_counter())
            finally:
                way.destroy()
            moments.append(time.perf_counter())
            create, link, destroy = taken[name]
            create.append(moments[1] - moments[0])
            link.append((moments[2] - moments[1]) / 2)
            destroy.append(moments[3] - moments[2])
    print(f"{machine_line()}; {hosts} hosts, {rounds} rounds alternated")
    for name, (create, link, destroy) in taken.items():
        print(f"{name:9s} set-up median {1e3 * statistics.median(create):6.1f} ms "
              f"(best {1e3 * min(create):6.1f}), link down or up "
              f"{1e3 * statistics.median(link):5.1f} ms, tear-down "
              f"{1e3 * statistics.median(destroy):5.1f} ms (best {1e3 * min(destroy):5.1f})")
    print(f"import pyroute2 in a fresh interpreter: {1e3 * _import_seconds():.0f} ms (best of 3)")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m qf_bench.libraries",
                                     description=__doc__.split("\n\n")[0])
    verbs = parser.add_subparsers(dest="verb", required=True)
    procs = verbs.add_parser("procs", help="one sample of a run's processes")
    procs.add_argument("--processes", type=int, default=8, help="children of the stand-in run")
    procs.add_argument("--samples", type=int, default=400, help="samples each way")
    netns = verbs.add_parser("netns", help="a multi-host run's network, ip against pyroute2")
    netns.add_argument("--hosts", type=int, default=10, help="hosts (10: --hosts per-quadcopter "
                       "with 7 quadcopters, 2 stations and the ground)")
    netns.add_argument("--rounds", type=int, default=10)
    args = parser.parse_args(argv)
    if args.verb == "procs":
        return measure_procs(args.processes, args.samples)
    return measure_netns(args.hosts, args.rounds)


if __name__ == "__main__":
    sys.exit(main())
