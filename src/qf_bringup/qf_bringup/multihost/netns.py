"""Network hosts on one machine: Linux network namespaces joined by a bridge.

Each host is a network namespace ``qfmh-<pid>-<host>`` with its loopback up and
one interface ``eth0``, the end of a veth pair whose other end is a port of the
bridge ``br0``. The bridge sits in a namespace of its own (``qfmh-<pid>-net``), so
nothing of a run ever appears in the machine's own (root) namespace: no route,
no interface, no address. The addresses come from :data:`SUBNET`, which exists
only inside the namespaces; the same subnet serves every run, since each run has
its own bridge. The prefix :data:`PREFIX` and the run's process id in every name
let a later run delete what a run that died left behind (:func:`remove_stale`).

A link fault is ``ip link set eth0 down`` (and ``up``) inside the host's
namespace: the host is cut off the bridge, as if its cable were pulled.

Processes join a namespace with ``setns(2)`` (:func:`enter`): a node process
before it executes its program (``qf_bringup.processes``, ``NodeProcess.netns``),
the entry script itself before rclpy creates any thread, so its monitor node
is on the ground host.

The network is built by the ``ip`` commands, not by pyroute2's netlink calls, on
purpose (``python -m qf_bench.libraries netns``, 10 hosts, on a loaded machine):
pyroute2 built it in 200 ms against 280 ms and tore it down in 3 ms against 36 ms,
but its import takes 200 ms (every ``run_mission.py`` imports this module), a link
fault takes it 14 ms against 4 ms, and it forks the calling process for every
namespace it makes or opens a socket in, a process that runs rclpy's threads when a
link fault comes. The commands are the ones a reader types to look at a run's
network, and an error names the command that failed.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import re
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Final

PREFIX: Final = "qfmh"
"""Every namespace of a multi-host run is named ``qfmh-<pid>-<host>``."""
SUBNET: Final = "10.77.0"
"""The private test subnet (/24), host addresses from .2 on."""
INTERFACE: Final = "eth0"
BRIDGE_HOST: Final = "net"
NETNS_DIR: Final = Path("/var/run/netns")
_CLONE_NEWNET: Final = 0x40000000
_NAME = re.compile(rf"^{PREFIX}-(\d+)-([a-z0-9]+)$")


class NetnsError(RuntimeError):
    """An ``ip`` command failed; the message has the command and what it said."""


def permitted() -> str | None:
    """None when this process may build namespaces, else the reason it may not."""
    if os.geteuid() != 0:
        return "network namespaces need root (ip netns add): run as root"
    try:
        _ip("netns", "list")
    except (NetnsError, OSError) as error:
        return f"ip netns is not available here: {error}"
    return None


def _ip(*args: str) -> str:
    command = ["ip", *args]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise NetnsError(f"{' '.join(command)}: {done.stderr.strip() or done.returncode}")
    return done.stdout


def namespaces() -> list[str]:
    """Names of the namespaces that exist now."""
    return [line.split()[0] for line in _ip("netns", "list").splitlines() if line.strip()]


def ours(pid: int | None = None) -> list[str]:
    """Namespaces named by :data:`PREFIX` (of the run ``pid`` only, when given)."""
    found = []
    for name in namespaces():
        match = _NAME.match(name)
        if match and (pid is None or int(match.group(1)) == pid):
            found.append(name)
    return found


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale() -> list[str]:
    """Delete the namespaces of runs whose entry script is gone; return their names."""
    removed = []
    for name in ours():
        match = _NAME.match(name)
        assert match is not None
        if not _alive(int(match.group(1))):
            with contextlib.suppress(NetnsError):
                _ip("netns", "del", name)
                removed.append(name)
    return removed


@dataclass(frozen=True)
class Host:
    """One network host of a run.

    :param name: short name, e.g. ``ground``, ``gs1``, ``f2``, ``q5`` (a-z, 0-9).
    :param netns: its namespace's name.
    :param address: its IPv4 address on :data:`SUBNET`.
    """

    name: str
    netns: str
    address: str


class Network:
    """The namespaces, bridge and links of one run; :meth:`destroy` removes them all.

    :param hosts: host names, in order (addresses .2, .3, ...).
    :param pid: the owning process (default: this one).
    :raises ValueError: for a bad or repeated host name, or more than 250 hosts.
    """

    def __init__(self, hosts: list[str], pid: int | None = None) -> None:
        self.pid = os.getpid() if pid is None else pid
        if len(set(hosts)) != len(hosts) or len(hosts) > 250:
            raise ValueError(f"hosts: expected at most 250 distinct names, found {hosts}")
        for name in hosts:
            if not re.fullmatch(r"[a-z0-9]+", name) or name == BRIDGE_HOST:
                raise ValueError(f"host name: expected a-z and 0-9 only (not {BRIDGE_HOST!r}), "
                                 f"found {name!r}")
        self.bridge = f"{PREFIX}-{self.pid}-{BRIDGE_HOST}"
        self.hosts = {name: Host(name, f"{PREFIX}-{self.pid}-{name}", f"{SUBNET}.{k + 2}")
                      for k, name in enumerate(hosts)}

    def create(self) -> None:
        """Build the bridge namespace, then each host's namespace and its link."""
        _ip("netns", "add", self.bridge)
        br = ("-n", self.bridge)
        _ip(*br, "link", "add", "br0", "type", "bridge")
        # every host hears every multicast packet (DDS discovery), no IGMP snooping
        _ip(*br, "link", "set", "br0", "type", "bridge", "mcast_snooping", "0")
        _ip(*br, "link", "set", "br0", "up")
        for k, host in enumerate(self.hosts.values()):
            _ip("netns", "add", host.netns)
            port = f"p{k}"
            _ip(*br, "link", "add", port, "type", "veth", "peer", "name", INTERFACE,
                "netns", host.netns)
            _ip(*br, "link", "set", port, "master", "br0", "up")
            hn = ("-n", host.netns)
            _ip(*hn, "link", "set", "lo", "up")
            _ip(*hn, "addr", "add", f"{host.address}/24", "dev", INTERFACE)
            _ip(*hn, "link", "set", INTERFACE, "up")

    def set_link(self, host: str, up: bool) -> None:
        """Plug ``host`` into the bridge, or pull its cable (``ip link set eth0 up|down``)."""
        _ip("-n", self.hosts[host].netns, "link", "set", INTERFACE, "up" if up else "down")

    def destroy(self) -> list[str]:
        """Delete every namespace of this run (its veths go with them); return any failures."""
        failures = []
        for name in ours(self.pid):
            try:
                _ip("netns", "del", name)
            except NetnsError as error:
                failures.append(str(error))
        return failures


def enter(netns: str) -> None:
    """Move the calling thread into the network namespace ``netns`` (``setns(2)``).

    :raises OSError: when the namespace does not exist or setns is refused.
    """
    fd = os.open(NETNS_DIR / netns, os.O_RDONLY)
    try:
        if ctypes.CDLL("libc.so.6", use_errno=True).setns(fd, _CLONE_NEWNET) != 0:
            errno = ctypes.get_errno()
            raise OSError(errno, f"setns into {netns}: {os.strerror(errno)}")
    finally:
        os.close(fd)
