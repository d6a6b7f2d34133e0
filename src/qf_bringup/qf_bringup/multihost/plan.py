"""One run over several network hosts (``tools/run_multihost.py``): which node runs where.

The hosts are network namespaces (:mod:`.netns`) on one bridge:

* ``ground``: the recorder and the entry script's monitor (the ground side);
* ``gs{F}``: the ground station of formation F, one host each;
* ``f{F}`` (``--hosts per-formation``): every plant and agent of formation F, one
  machine per formation; or ``q{i}`` (``per-quadcopter``): quadcopter i's plant and
  agent, its companion computer;
* ``single``: every node on one host in one namespace, the baseline that the
  figures of the other two are compared with (same transport, same settings).

The nodes talk DDS over UDP only (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``): Fast DDS's
shared-memory transport would join processes of different namespaces through
``/dev/shm`` and bypass the network, so a pulled link would cut nothing.
Discovery is multicast on the subnet (``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``),
or, with ``static-peers``, unicast to every host's address
(``ROS_STATIC_PEERS``, discovery range ``LOCALHOST``: no multicast at all).

A host's clock offset (``--clock-offset HOST=S``) reaches its nodes as
``QF_CLOCK_OFFSET`` (:mod:`qf_core.clock_offset`). A link fault pulls a host's
cable at a mission time and plugs it back in after its duration.
"""

from __future__ import annotations

import argparse
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from qf_core.clock_offset import CLOCK_OFFSET_ENV, MAX_OFFSET
from qf_core.node_kinds import NodeKind
from qf_mission import Mission
from qf_mission.fault_events import FaultEdge, FaultEvent

from .. import processes as proc
from ..fault_injection import OtherFault
from ..run import Run
from .netns import Network

HOSTS: Final = ("per-formation", "per-quadcopter", "single")
"""``run_multihost.py --hosts``: how the nodes are spread over network hosts."""
DISCOVERY: Final = ("multicast", "static-peers")
"""``run_multihost.py --discovery``: DDS discovery by multicast, or unicast to static peers."""
GROUND: Final = "ground"
LINK_DOWN: Final = "link_down"
"""The fault kind of a pulled link (``--link-down``)."""


def host_of(node: proc.NodeSpec, hosts: str) -> str:
    """The host a node runs on (see the module docstring)."""
    if hosts == "single" or node.kind == NodeKind.RECORDER:
        return GROUND
    if node.kind == NodeKind.GROUND_STATION:
        return f"gs{node.formation}"
    return f"f{node.formation}" if hosts == "per-formation" else f"q{node.agent}"


@dataclass(frozen=True)
class LinkFault:
    """A host's link down at mission time ``at`` [s], back up after ``duration`` [s].

    :param duration: None: down to the end of the run.
    """

    host: str
    at: float
    duration: float | None = None
    kind: str = LINK_DOWN

    @property
    def until(self) -> float:
        return math.inf if self.duration is None else self.at + self.duration


_LINK = re.compile(r"^([a-z0-9]+)@([0-9.]+)(?:\+([0-9.]+))?$")


def link_fault(text: str) -> LinkFault:
    """``HOST@AT[+DURATION]`` (seconds of mission time), e.g. ``gs1@20+8``."""
    match = _LINK.match(text)
    try:
        if match is None:
            raise ValueError
        at, duration = float(match.group(2)), match.group(3)
        return LinkFault(match.group(1), at, None if duration is None else float(duration))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected HOST@AT[+DURATION] (e.g. gs1@20+8), found {text!r}") from None


def clock_offset(text: str) -> tuple[str, float]:
    """``HOST=SECONDS``, e.g. ``gs2=-2``: that host's clocks run SECONDS ahead."""
    host, _, value = text.partition("=")
    try:
        offset = float(value)
    except ValueError:
        offset = math.nan
    if not re.fullmatch(r"[a-z0-9]+", host) or not math.isfinite(offset) \
            or abs(offset) > MAX_OFFSET:
        raise argparse.ArgumentTypeError(
            f"expected HOST=SECONDS with |SECONDS| <= {MAX_OFFSET:g} (e.g. gs2=-2), "
            f"found {text!r}")
    return host, offset


class MultihostRun(Run):
    """A :class:`Run` whose processes run on the hosts of a :class:`Network`.

    :param hosts: one of :data:`HOSTS`.
    :param discovery: one of :data:`DISCOVERY`.
    :param links: link faults to apply.
    :param offsets: host -> clock offset [s].
    :raises ValueError: naming the host or process, when a fault or offset names an
        unknown host, or the layout puts nodes of two hosts into one process.
    """

    RECORD_WHERE_PRODUCED = False
    """The recorder keeps the ground-side recording (docs/deployment.md): a
    quadcopter's computer is not where the bag is."""

    def __init__(self, mission: Mission, mission_file: Path, bag: Path, domain: int,
                 layout: str, executor: str, clock: str, hosts: str, discovery: str,
                 links: list[LinkFault], offsets: dict[str, float],
                 respawn_limit: int = 0) -> None:
        super().__init__(mission, mission_file, bag, domain, layout, executor, clock,
                         respawn_limit)
        self.hosts_mode, self.discovery = hosts, discovery
        names = [GROUND] + sorted({host_of(n, hosts) for n in self.nodes} - {GROUND})
        self.network = Network(names)
        for what, host in [("--link-down", f.host) for f in links] + [
                ("--clock-offset", h) for h in offsets]:
            if host not in self.network.hosts:
                raise ValueError(f"{what}: no host {host!r} in this run "
                                 f"(hosts: {', '.join(self.network.hosts)})")
        self.offsets, self.links = offsets, links
        peers = ";".join(h.address for h in self.network.hosts.values())
        self.host_env = {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
        if discovery == "static-peers":
            self.host_env |= {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                              "ROS_STATIC_PEERS": peers}
        else:
            self.host_env |= {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_STATIC_PEERS": ""}
        for p in self.processes:
            where = {host_of(n, hosts) for n in p.nodes}
            if len(where) != 1:
                raise ValueError(f"--layout {layout} puts nodes of hosts {sorted(where)} into "
                                 f"one process ({p.name}): use --layout per-quadcopter or "
                                 "per-node with --hosts per-quadcopter")
            machine = self.network.hosts[where.pop()]
            p.netns = machine.netns
            p.host_env = dict(self.host_env)
            if machine.name in offsets:
                p.host_env[CLOCK_OFFSET_ENV] = repr(offsets[machine.name])
        for fault in links:
            self.faults.pending.push(FaultEvent(fault.at, FaultEdge.BEGIN, fault))
            if fault.duration is not None:
                self.faults.pending.push(FaultEvent(fault.until, FaultEdge.END, fault))

    def host_of_process(self, process: proc.NodeProcess) -> str:
        return next(h.name for h in self.network.hosts.values() if h.netns == process.netns)

    def apply_other(self, event: FaultEvent[OtherFault], now: float) -> None:
        fault = event.fault
        if not isinstance(fault, LinkFault):
            super().apply_other(event, now)
            return
        up = event.edge == FaultEdge.END
        self.network.set_link(fault.host, up)
        print(f"[fault t={now:6.1f} s] {LINK_DOWN} {event.label}: host {fault.host} "
              f"({self.network.hosts[fault.host].address}) link {'up' if up else 'down'}",
              flush=True)

    def describe(self) -> dict[str, object]:
        """What ``summary.json`` says of the hosts (key ``multihost``)."""
        where: dict[str, list[str]] = {}
        for n in self.nodes:
            where.setdefault(host_of(n, self.hosts_mode), []).append(n.name)
        return {
            "hosts": self.hosts_mode, "discovery": self.discovery,
            "graph_up_after_s": self.graph_up_after,
            "nodes": {h.name: {"address": h.address, "clock_offset_s": self.offsets.get(
                h.name, 0.0), "nodes": where.get(h.name, [])}
                for h in self.network.hosts.values()},
            "link_faults": [{"host": f.host, "at": f.at, "duration": f.duration}
                            for f in self.links],
        }
