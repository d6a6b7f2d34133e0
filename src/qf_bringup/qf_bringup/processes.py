"""Which nodes a mission needs, how they are grouped into processes, starting and stopping them.

A node alone in a process runs as ``python -m PACKAGE.MODULE --ros-args ...``,
the executable ``ros2 run`` starts on a ROS install; several nodes share a
process through ``qf_bringup.container`` (one executor, the same node names,
topics and parameters). Children die with the entry script
(PR_SET_PDEATHSIG), so no run leaves orphans.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from qf_bag.recorder_node import RecorderSettings
from qf_core.names import formation_namespace, quad_namespace, quad_topic, station_name
from qf_core.node_kinds import QUADCOPTER_KINDS, NodeKind
from qf_core.signing import RunKeys, agent_holder
from qf_mission import Mission
from qf_mission.geofence import NO_FENCE_PARAMETERS

from .multihost.netns import enter
from .node_spec import NodeSpec

_PR_SET_PDEATHSIG = 1


LAYOUTS: tuple[str, ...] = ("per-node", "per-quadcopter", "per-formation", "pool")
"""How nodes are grouped into processes (``run_mission.py --layout``).

``per-node``: every node its own process (what ``ros2 run`` starts);
``per-quadcopter``: a quadcopter's plant and agent share a process;
``per-formation``: all plants and agents of a formation share a process;
``pool``: the plants and agents are spread over one process per core.
Ground stations and the recorder always run alone: a station is its own
computer in the paper (killing it must not take quadcopters with it), and
the recorder must outlive everything it records.
"""

AUTO_LAYOUT = "auto"
"""``run_mission.py --layout auto`` (the default): :data:`DEFAULT_LAYOUTS` for the clock."""
DEFAULT_LAYOUTS: dict[str, str] = {"wall": "per-formation", "lockstep": "per-formation"}
"""The layout ``auto`` stands for, per ``--clock``: the best measured on the paper
scenario on 2 cores (docs/performance.md, "Default layouts", has the figures).
Wall: the highest control rate and the least CPU per mission second, a third of
per-node's memory. Lockstep: the best real-time factor, and unlike ``pool`` its
processes stay one formation large as the fleet grows (rclpy's executor costs
grow with the entities of a process: a 49-quadcopter pool crawled)."""


def resolve_layout(layout: str, clock: str) -> str:
    """The layout a run uses: ``layout``, or for ``auto`` the default of ``clock``.

    :raises ValueError: for an unknown layout or clock, naming it.
    """
    if layout != AUTO_LAYOUT:
        if layout not in LAYOUTS:
            raise ValueError(f"layout: expected {AUTO_LAYOUT} or one of {', '.join(LAYOUTS)}, "
                             f"found {layout!r}")
        return layout
    if clock not in DEFAULT_LAYOUTS:
        raise ValueError(f"clock: expected one of {', '.join(DEFAULT_LAYOUTS)}, found {clock!r}")
    return DEFAULT_LAYOUTS[clock]


@dataclass
class NodeProcess:
    """One process of a run, hosting one node or several (a container)."""

    label: str  # the node name, or container_<what it hosts>
    nodes: list[NodeSpec]
    executor: str = "lean"
    popen: subprocess.Popen[bytes] | None = field(default=None, repr=False)
    netns: str = ""  # the network namespace it runs in (:mod:`.netns`); "": this one
    host_env: dict[str, str] = field(default_factory=dict)  # set over the run's environment
    recorded: tuple[str, ...] = ()  # topics it records itself (:func:`record_where_produced`)
    bag: str = ""  # the run's bag folder, where it records them
    plants_step_on_clock: bool = False  # lockstep in one phase (qf_lockstep.node_side)

    @property
    def name(self) -> str:
        return self.label

    @property
    def kind(self) -> NodeKind | None:
        """The kind of its one node; None for a container of several."""
        return self.nodes[0].kind if len(self.nodes) == 1 else None

    def command(self, spec_dir: Path) -> list[str]:
        if len(self.nodes) == 1:
            return self.nodes[0].command()
        spec: dict[str, object] = {"executor": self.executor, "nodes": [
            n.as_json() for n in self.nodes]}
        if self.plants_step_on_clock:
            spec["plants_step_on_clock"] = True
        if self.recorded:
            spec["record"] = {"bag": self.bag, "part": self.label.strip("/").replace("/", "_"),
                              "topics": list(self.recorded)}
        path = spec_dir / f"{self.label.strip('/').replace('/', '_')}.json"
        path.write_text(json.dumps(spec, indent=1))
        return [sys.executable, "-m", "qf_ros.bootstrap", "qf_bringup.container", str(path)]

    @property
    def running(self) -> bool:
        return self.popen is not None and self.popen.poll() is None


RESIGNAL_PERIOD = 2.0  # [s] between stop signals to a process that has not reacted


def die_with_parent() -> None:  # runs in the child before exec
    """SIGTERM to this child when the process that started it (the entry script) dies."""
    with contextlib.suppress(OSError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


def _child_setup(netns: str = "") -> None:  # runs in the child before exec
    """Die with the entry script, and ignore stop signals until the child handles them.

    With ``netns`` the child moves into that network namespace first (:func:`.netns.enter`).

    Python itself imports for tens of milliseconds before ``qf_ros.bootstrap``
    installs its handlers; a SIGINT in that window would end the child with a
    traceback from ``site``. Ignored there, the signal is lost instead, and
    :func:`stop` sends it again.
    """
    if netns:
        enter(netns)
    die_with_parent()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_IGN)


def start(process: NodeProcess, log_dir: Path, env: dict[str, str]) -> None:
    log_dir.mkdir(parents=True, exist_ok=True)
    log = open(log_dir / (process.label.strip("/").replace("/", "_") + ".log"), "ab")  # noqa: SIM115
    process.popen = subprocess.Popen(
        process.command(log_dir), stdout=log, stderr=subprocess.STDOUT,
        env={**env, **process.host_env}, preexec_fn=functools.partial(_child_setup, process.netns),
        stdin=subprocess.DEVNULL,
    )
    log.close()


def stop(processes: list[NodeProcess], timeout: float) -> None:
    """SIGINT (again every :data:`RESIGNAL_PERIOD` while ignored), SIGKILL after ``timeout``."""
    deadline = time.monotonic() + timeout
    while True:
        running = [p for p in processes if p.running]
        if not running:
            return
        if time.monotonic() >= deadline:
            break
        for p in running:
            assert p.popen is not None
            p.popen.send_signal(signal.SIGINT)
        resend = min(deadline, time.monotonic() + RESIGNAL_PERIOD)
        for p in running:
            assert p.popen is not None
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.popen.wait(max(0.0, resend - time.monotonic()))
    for p in processes:
        if p.running:
            assert p.popen is not None
            p.popen.kill()
            p.popen.wait()


def kill(process: NodeProcess) -> None:
    """kill -9: the fault a crashed or powered-off computer is."""
    if process.running:
        assert process.popen is not None
        process.popen.kill()
        process.popen.wait()


def standby_peers(formations: tuple[int, ...]) -> dict[int, int]:
    """Hot-standby pairs of ground stations: the 1st and 2nd formation, the 3rd and 4th, ...

    A station backs up exactly one peer and is backed up by it (``standby.py``).
    With an odd number of formations the last one has no peer (0).
    """
    peers = {f: 0 for f in formations}
    for a, b in zip(formations[0::2], formations[1::2]):
        peers[a], peers[b] = b, a
    return peers


def key_holders(mission: Mission) -> list[str]:
    """Who gets a key pair of the run (:func:`qf_core.signing.write_run_keys`): every
    ground station and every agent."""
    return [*(station_name(f) for f in mission.formation_ids),
            *(agent_holder(a.id) for f in mission.formations for a in f.agents)]


def mission_nodes(mission: Mission, mission_file: Path, bag_path: Path,
                  use_sim_time: bool = False, lockstep: bool = False,
                  keys: RunKeys | None = None) -> list[NodeSpec]:
    """Recorder, then per formation its ground station, plants and agents.

    :param lockstep: every node on sim time, the stations, plants and agents
        taking part in the lockstep barrier (:mod:`qf_lockstep.node_side`).
    :param keys: the run's keys (:func:`qf_core.signing.write_run_keys`, for
        :func:`key_holders`): each station and agent is given the file of its own
        private key, none of another's, and the public folder. Without keys they are
        given none and refuse to start.
    """
    nodes = [NodeSpec(NodeKind.RECORDER, "/",
                      {"use_sim_time": use_sim_time or lockstep, "bag_path": str(bag_path)})]
    common: dict[str, object] = {"use_sim_time": use_sim_time or lockstep}
    if lockstep:
        common["lockstep"] = True
    peers = standby_peers(mission.formation_ids)
    for plan in mission.formations:
        peer = peers[plan.id]
        ns = formation_namespace(plan.id)
        nodes.append(NodeSpec(
            NodeKind.GROUND_STATION, ns,
            {**common, "mission_file": str(mission_file.resolve()), "formation": plan.id,
             "peer_formation": peer, **_key_files(keys, station_name(plan.id))}, plan.id))
        for agent in plan.agents:
            nodes += quad_nodes(mission, plan.id, agent.id, agent.offset,
                                agent.initial_position, plan.relay_sources(agent.id),
                                plan.agent_ids, common, keys)
    return nodes


def _key_files(keys: RunKeys | None, holder: str) -> dict[str, object]:
    """The key parameters of ``holder``'s node: its own private key, the public folder."""
    if keys is None:
        return {}
    return {"key_file": str(keys.private(holder)), "public_keys": str(keys.public)}


def quad_nodes(mission: Mission, formation: int, agent: int, offset: Sequence[float],
               initial_position: Sequence[float], relay_neighbours: Sequence[int],
               members: Sequence[int], common: Mapping[str, object],
               keys: RunKeys | None) -> list[NodeSpec]:
    """The plant and the agent of one quadcopter of ``formation``.

    :param offset: its formation offset Δ [m; world].
    :param initial_position: where its plant starts [m; world].
    :param relay_neighbours: the quadcopters it takes relays from.
    :param members: the quadcopters of its formation (it watches the others' statuses
        for the separation guard; the other formation is kept apart in height by the
        stations).
    :param common: ``use_sim_time`` and ``lockstep``, as for every node of the run.
    :param keys: the run's keys; the agent is given its own private key (and trusts
        its station, the station's hot-standby peer and its relay neighbours).
    """
    plan = mission.formation(formation)
    fence = (NO_FENCE_PARAMETERS if mission.geofence is None
             else mission.geofence.parameters())
    disturbance = {} if mission.disturbance is None else mission.disturbance.parameters()
    qns = quad_namespace(formation, agent)
    return [
        NodeSpec(NodeKind.PLANT, qns,
                 {**common, "formation": formation, "agent": agent, "mass": plan.mass,
                  "initial_position": [float(v) for v in initial_position], **fence,
                  **disturbance},
                 formation, agent),
        NodeSpec(NodeKind.AGENT, qns,
                 {**common, "formation": formation, "agent": agent, "scheme": plan.scheme,
                  "feedforward": plan.feedforward,
                  "mass": plan.mass, "formation_offset": [float(v) for v in offset],
                  "relay_neighbours": list(relay_neighbours) or [0],
                  "watch_namespaces": [quad_namespace(formation, a) for a in members
                                       if a != agent],
                  "min_separation": mission.min_separation, **fence,
                  "peer_formation": standby_peers(mission.formation_ids)[formation],
                  **_key_files(keys, agent_holder(agent))},
                 formation, agent)]


def group_processes(nodes: list[NodeSpec], layout: str, cores: int,
                    executor: str = "lean") -> list[NodeProcess]:
    """Group ``nodes`` into processes by ``layout`` (see :data:`LAYOUTS`).

    The recorder comes first, so it is started first and stopped last.

    :raises ValueError: for an unknown layout or ``cores`` < 1.
    """
    if layout not in LAYOUTS:
        raise ValueError(f"layout: expected one of {', '.join(LAYOUTS)}, found {layout!r}")
    if cores < 1:
        raise ValueError(f"cores: expected at least 1, found {cores}")
    alone = [n for n in nodes if n.kind not in QUADCOPTER_KINDS]
    quads = [n for n in nodes if n.kind in QUADCOPTER_KINDS]
    processes = [NodeProcess(n.name, [n]) for n in alone]
    if layout == "per-node":
        return processes + [NodeProcess(n.name, [n]) for n in quads]
    groups: dict[str, list[NodeSpec]] = {}
    quad_ids = sorted({(n.formation, n.agent) for n in quads})
    for n in quads:
        if layout == "per-quadcopter":
            key = quad_namespace(n.formation, n.agent)
        elif layout == "per-formation":
            key = formation_namespace(n.formation)
        else:  # pool: whole quadcopters, dealt round-robin over the cores
            key = f"/pool{quad_ids.index((n.formation, n.agent)) % cores + 1}"
        groups.setdefault(key, []).append(n)
    return processes + [NodeProcess(f"container{key.replace('/', '_')}", members, executor)
                        for key, members in groups.items()]


PRODUCED_TOPICS: tuple[str, ...] = ("odom", "control", "relay")
"""A quadcopter's topics that only the quadcopters of its formation read: recorded by
the process that produces them (odometry and control at 100 Hz; relays too, which only
its neighbours take, so that they need not cross DDS to the recorder either)."""


def record_where_produced(processes: list[NodeProcess]) -> tuple[str, ...]:
    """Have each composed process record :data:`PRODUCED_TOPICS` of its quadcopters itself.

    A container (lean executor) hands odometry and control between its plants and
    agents in the process (:mod:`qf_ros.handoff`); recorded by the run's recorder
    instead, every one of those messages would still go through DDS to another
    process. So the container writes them to its own part of the bag
    (:mod:`qf_bag.join`), the recorder leaves them out (``exclude_topics``), and the
    parts are joined into the bag at the end of the run.

    :return: every topic now recorded where it is produced.
    """
    recorder = next((n for p in processes for n in p.nodes if n.kind == NodeKind.RECORDER),
                    None)
    if recorder is None:
        return ()
    bag = str(recorder.parameters.get("bag_path", ""))
    recorded: list[str] = []
    for process in processes:
        if len(process.nodes) < 2 or process.executor != "lean":
            continue  # a node alone, or an executor that does not run the hand-off
        quads = sorted({(n.formation, n.agent) for n in process.nodes
                        if n.kind in QUADCOPTER_KINDS})
        process.recorded = tuple(quad_topic(f, i, name) for f, i in quads
                                 for name in PRODUCED_TOPICS)
        process.bag = bag
        recorded += process.recorded
    if recorded:
        recorder.parameters["exclude_topics"] = [*RecorderSettings().exclude_topics, *recorded]
    return tuple(recorded)


def run_environment(domain_id: int) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    # Fast DDS publishes synchronously by default: a reliable publish then waits
    # on every reader in other processes, which stalled 100 Hz control loops for
    # hundreds of milliseconds with 17 processes on 2 cores. Asynchronous
    # publishing hands the sample to the middleware's sender thread.
    env.setdefault("RMW_FASTRTPS_PUBLICATION_MODE", "ASYNCHRONOUS")
    # A node's matrices are 12x12 to 20x20: OpenBLAS's threads only contend for the
    # cores the run's processes need (a 20x20 matrix exponential took 8 ms instead of
    # 0.03 ms on a loaded 2-core machine).
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    return env
