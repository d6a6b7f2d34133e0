"""Which processes a mission needs, and starting and stopping them.

Every node runs as its own process (``python -m PACKAGE.MODULE --ros-args
...``), the same executables ``ros2 run`` starts on a ROS install. Children die
with the entry script (PR_SET_PDEATHSIG), so no run leaves orphans.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from qf_common.names import formation_namespace, quad_namespace
from qf_ground_station.planner import Mission

_PR_SET_PDEATHSIG = 1


@dataclass
class NodeProcess:
    """One node process: what to run and, once started, the process."""

    name: str  # full node name, e.g. /formation1/quad2/agent
    module: str
    namespace: str
    node: str
    parameters: dict[str, object]
    kind: str  # recorder, ground_station, plant, agent
    formation: int = 0
    agent: int = 0
    popen: subprocess.Popen[bytes] | None = field(default=None, repr=False)

    def command(self) -> list[str]:
        args = [sys.executable, "-m", self.module, "--ros-args", "-r", f"__node:={self.node}"]
        if self.namespace != "/":
            args += ["-r", f"__ns:={self.namespace}"]
        for key, value in self.parameters.items():
            args += ["-p", f"{key}:={json.dumps(value)}"]
        return args

    @property
    def running(self) -> bool:
        return self.popen is not None and self.popen.poll() is None


def _die_with_parent() -> None:  # runs in the child before exec
    with contextlib.suppress(OSError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


def start(process: NodeProcess, log_dir: Path, env: dict[str, str]) -> None:
    log_dir.mkdir(parents=True, exist_ok=True)
    log = open(log_dir / (process.name.strip("/").replace("/", "_") + ".log"), "ab")  # noqa: SIM115
    process.popen = subprocess.Popen(
        process.command(), stdout=log, stderr=subprocess.STDOUT, env=env,
        preexec_fn=_die_with_parent, stdin=subprocess.DEVNULL,
    )
    log.close()


def stop(processes: list[NodeProcess], timeout: float) -> None:
    """SIGINT, wait up to ``timeout`` s, then SIGKILL what is left."""
    for p in processes:
        if p.running:
            assert p.popen is not None
            p.popen.send_signal(signal.SIGINT)
    deadline = time.monotonic() + timeout
    for p in processes:
        if p.popen is None:
            continue
        try:
            p.popen.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.popen.kill()
            p.popen.wait()


def kill(process: NodeProcess) -> None:
    """kill -9: the fault a crashed or powered-off station is."""
    if process.running:
        assert process.popen is not None
        process.popen.kill()
        process.popen.wait()


def mission_processes(mission: Mission, mission_file: Path, bag_path: Path,
                      use_sim_time: bool = False) -> list[NodeProcess]:
    """Recorder, then per formation its ground station, plants and agents."""
    common: dict[str, object] = {"use_sim_time": use_sim_time}
    processes = [NodeProcess("/recorder", "qf_bag.recorder_node", "/", "recorder",
                             {**common, "bag_path": str(bag_path)}, "recorder")]
    formations = mission.formation_ids
    all_quads = [(f.id, a.id) for f in mission.formations for a in f.agents]
    for plan in mission.formations:
        peer = next((f for f in formations if f != plan.id), 0)
        ns = formation_namespace(plan.id)
        processes.append(NodeProcess(
            f"{ns}/ground_station", "qf_ground_station.ground_station_node", ns, "ground_station",
            {**common, "mission_file": str(mission_file.resolve()), "formation": plan.id,
             "peer_formation": peer}, "ground_station", plan.id))
        for agent in plan.agents:
            qns = quad_namespace(plan.id, agent.id)
            processes.append(NodeProcess(
                f"{qns}/plant", "qf_plant_sim.plant_node", qns, "plant",
                {**common, "formation": plan.id, "agent": agent.id, "mass": plan.mass,
                 "initial_position": [float(v) for v in agent.initial_position]},
                "plant", plan.id, agent.id))
            processes.append(NodeProcess(
                f"{qns}/agent", "qf_agent.agent_node", qns, "agent",
                {**common, "formation": plan.id, "agent": agent.id, "scheme": plan.scheme,
                 "mass": plan.mass, "formation_offset": [float(v) for v in agent.offset],
                 "relay_neighbours": list(plan.relay_sources(agent.id)) or [0],
                 # the nearest neighbour among its own formation: the other
                 # formation is kept apart in height by the stations
                 "watch_namespaces": [quad_namespace(f, a) for f, a in all_quads
                                      if f == plan.id and a != agent.id]},
                "agent", plan.id, agent.id))
    return processes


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
    return env
