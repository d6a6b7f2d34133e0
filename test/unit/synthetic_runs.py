"""Synthetic qf bags for the analysis and playback tests, and the command-line tools.

Imported by the test modules as a plain module (pytest puts ``test/unit`` on the
path of its test files):

* :class:`SyntheticBag`: messages of a made-up run, written with ``qf_bag``'s
  ``BagWriter`` and ``qf_typestore`` as the recorder would;
* :func:`build_plan_run`: a run that flies a mission file through first-order
  lags, with a scripted failover (``test_analyze_bag.py``, ``test_summary.py``);
* :func:`tool`: a script of ``tools/`` imported as a module, by its path.
"""

from __future__ import annotations

import importlib.util
import math
import shutil
import sys
from collections.abc import Iterable
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from qf_bag.typestore import qf_typestore
from qf_bag.writer import BagWriter
from qf_mission import load_mission
from qf_mission.virtual_leader import VirtualLeaderTrajectory

TOOLS = Path(__file__).resolve().parents[2] / "tools"
"""The command-line scripts."""


def tool(name: str) -> ModuleType:
    """The script ``tools/<name>.py`` as a module (imported once, by its path)."""
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, TOOLS / f"{name}.py")
        assert spec is not None and spec.loader is not None, name
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


BAG_START_NS = 1_700_000_000 * 10**9
"""Receive time of the first message of every synthetic bag [ns since epoch]."""
NEVER = QosTime(9223372036, 854775807)


def offered_qos(reliable: bool = True, transient_local: bool = False, depth: int = 10) -> Qos:
    """An offered-QoS entry as the recorder writes it."""
    return Qos(QosHistory.KEEP_LAST, depth,
               QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
               NEVER, NEVER, QosLiveliness.AUTOMATIC, NEVER, False)


class SyntheticBag:
    """Messages of a made-up run, written sorted by receive time on :meth:`write`.

    Times ``t`` are seconds since the bag start (the first message should be at 0).
    """

    def __init__(self) -> None:
        self.store = qf_typestore()
        self.types = self.store.types
        self.items: list[tuple[int, str, str, Any]] = []
        self.qos: dict[str, Qos] = {}

    # -- message parts ------------------------------------------------------
    def _ns(self, t: float) -> int:
        return BAG_START_NS + int(round(t * 1e9))

    def time(self, t: float) -> Any:
        ns = self._ns(t)
        return self.types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)

    def header(self, t: float, frame: str = "world") -> Any:
        return self.types["std_msgs/msg/Header"](stamp=self.time(t), frame_id=frame)

    def point(self, p: Iterable[float]) -> Any:
        x, y, z = (float(v) for v in p)
        return self.types["geometry_msgs/msg/Point"](x=x, y=y, z=z)

    def vector(self, p: Iterable[float]) -> Any:
        x, y, z = (float(v) for v in p)
        return self.types["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)

    def add(self, topic: str, msgtype: str, t_receive: float, msg: Any,
            qos: Qos | None = None) -> None:
        self.items.append((self._ns(t_receive), topic, msgtype, msg))
        self.qos.setdefault(topic, qos or offered_qos())

    def signature(self, msgtype: str, name: str = "signature") -> Any:
        """Zeros the length of ``msgtype``'s signature field ``name``, as the definition in
        the store has it."""
        fields = dict(self.store.fielddefs[msgtype][1])
        return np.zeros(int(fields[name][1][1]), dtype=np.uint8)

    def pose(self, position: Iterable[float]) -> Any:
        T = self.types
        return T["geometry_msgs/msg/Pose"](
            position=self.point(position),
            orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))

    # -- messages -------------------------------------------------------------
    def odom(self, formation: int, agent: int, t: float, position: Iterable[float],
             delay: float = 0.0) -> None:
        T = self.types
        twist = T["geometry_msgs/msg/Twist"](linear=self.vector((0, 0, 0)),
                                             angular=self.vector((0, 0, 0)))
        msg = T["nav_msgs/msg/Odometry"](
            header=self.header(t), child_frame_id=f"quad{agent}/base_link",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=self.pose(position),
                                                           covariance=np.zeros(36)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist,
                                                             covariance=np.zeros(36)))
        self.add(f"/formation{formation}/quad{agent}/odom", "nav_msgs/msg/Odometry", t + delay,
                 msg)

    def control(self, formation: int, agent: int, t: float, u: Iterable[float]) -> None:
        thrust, yaw, pitch, roll = (float(v) for v in u)
        msg = self.types["qf_interfaces/msg/ControlInput"](
            header=self.header(t, ""), thrust=thrust, tau_yaw=yaw, tau_pitch=pitch,
            tau_roll=roll)
        self.add(f"/formation{formation}/quad{agent}/control", "qf_interfaces/msg/ControlInput",
                 t, msg)

    def status(self, formation: int, agent: int, t: float, *, scheme: str, source: str,
               mode: str, station: str, phase: str, command_age: float,
               commanded: Iterable[float], position: Iterable[float],
               formation_error: Iterable[float] | None = None,
               reference: Iterable[float] | None = None, control_rate: float = 100.0,
               min_stable_rate: float = 17.2) -> None:
        commanded, position = list(commanded), list(position)
        error = (list(formation_error) if formation_error is not None
                 else [p - c for p, c in zip(position, commanded)])
        msg = self.types["qf_interfaces/msg/AgentStatus"](
            header=self.header(t), agent=agent, formation=formation, scheme=scheme,
            command_source=source, mode=mode, station=station, phase=phase,
            command_age=float(command_age), commanded_position=self.point(commanded),
            reference=self.point(commanded if reference is None else reference),
            position=self.point(position), yaw=0.0, tracking_error=self.vector(error),
            formation_error=self.vector(error), control_effort=0.0, nearest_neighbour=0,
            nearest_neighbour_distance=math.nan, geofence_clamped=False,
            separation_hold=False, refused_inputs=0, refused_unsigned=0, refused_bad_signature=0,
            refused_replayed=0, refused_out_of_window=0, odometry_age=0.0, odometry_lost=False,
            control_rate=control_rate, min_stable_rate=min_stable_rate, law_period=0.01)
        self.add(f"/formation{formation}/quad{agent}/status", "qf_interfaces/msg/AgentStatus",
                 t, msg)

    def uplink(self, formation: int, agent: int, t: float, *, mission_time: float, phase: str,
               position: Iterable[float], station: str, seq: int, delay: float = 0.0) -> None:
        msg = self.command(formation, t, mission_time=mission_time, phase=phase,
                           position=position, station=station, seq=seq)
        self.add(f"/formation{formation}/quad{agent}/uplink",
                 "qf_interfaces/msg/VirtualLeaderCommand", t + delay, msg)

    def command(self, formation: int, t: float, *, mission_time: float, phase: str,
                position: Iterable[float], station: str, seq: int) -> Any:
        return self.types["qf_interfaces/msg/VirtualLeaderCommand"](
            header=self.header(t), formation=formation, station=station, seq=seq, phase=phase,
            mission_time=float(mission_time), position=self.point(position), yaw=0.0,
            shape="", offsets=[], members=np.zeros(0, dtype=np.uint32),
            velocity=self.types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
            acceleration=self.types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
            session=1, signature=self.signature("qf_interfaces/msg/VirtualLeaderCommand"))

    def heartbeat(self, formation: int, t: float, *, covering: Iterable[int], phase: str,
                  mission_time: float, altitude: float, note: str = "") -> None:
        cover = [int(c) for c in covering]
        msg = self.types["qf_interfaces/msg/GroundStationStatus"](
            header=self.header(t), station=f"formation{formation}/ground_station",
            formation=formation, covering=np.array(cover, dtype=np.uint32),
            covering_mission_time=np.full(len(cover), float(mission_time)),
            covering_altitude=np.full(len(cover), float(altitude)),
            covering_position=[self.point((0.0, 0.0, altitude)) for _ in cover], phase=phase,
            mission_time=float(mission_time), commanded_altitude=float(altitude),
            altitude_hold=False, note=note, agents_lost=np.array([], dtype=np.uint32),
            shape="", members=np.zeros(0, dtype=np.uint32),
            offsets=[], refused_heartbeats=0, session=1, seq=1,
            signature=self.signature("qf_interfaces/msg/GroundStationStatus"))
        self.add(f"/formation{formation}/ground_station/status",
                 "qf_interfaces/msg/GroundStationStatus", t, msg)

    def leader(self, formation: int, t: float, position: Iterable[float]) -> None:
        msg = self.types["geometry_msgs/msg/PoseStamped"](header=self.header(t),
                                                          pose=self.pose(position))
        self.add(f"/formation{formation}/virtual_leader", "geometry_msgs/msg/PoseStamped", t, msg)

    # -- output ---------------------------------------------------------------
    def write(self, path: Path) -> Path:
        """Write the bag folder ``path`` (must not exist); return it."""
        with BagWriter(path, self.store) as bag:
            for t_ns, topic, msgtype, msg in sorted(self.items, key=lambda item: item[0]):
                if not bag.has_topic(topic):
                    bag.add_topic(topic, msgtype, (self.qos[topic],))
                bag.write(topic, t_ns, bytes(self.store.serialize_cdr(msg, msgtype)))
        return path


# --------------------------------------------------------------------------
# A run that flies a mission file
# --------------------------------------------------------------------------

MISSION_TEXT = """\
mission:
  name: synthetic_all_phases
  min_separation: 5.0
  min_altitude_separation: 8.0
  footprint_margin: 5.0
formations:
  - id: 1
    scheme: servo
    mass: 2.0
    agents:
      - {id: 1, offset: [-10, 0, 0], initial_position: [-14, 63, 0]}
      - {id: 2, offset: [20, -20, 0], initial_position: [16, 45, 0]}
      - {id: 3, offset: [20, 20, 0], initial_position: [25, 77, 0]}
    relay_graph: {1: [2, 3], 2: [1, 3], 3: [1, 2]}
    plan:
      start: [0, 60, 10]
      yaw: 0.0
      legs:
        - {phase: join, duration: 8}
        - {phase: track, to: [20, 60, 12], speed: 2.0}
        - {phase: hover, duration: 8}
  - id: 2
    scheme: model_following
    mass: 3.0
    agents:
      - {id: 4, offset: [-50, 20, 0], initial_position: [-44, 26, 0]}
      - {id: 5, offset: [30, 20, 0], initial_position: [36, 14, 0]}
      - {id: 6, offset: [-30, -20, 0], initial_position: [-34, -26, 0]}
      - {id: 7, offset: [50, -20, 0], initial_position: [45, -14, 0]}
    plan:
      start: [0, 0, 10]
      yaw: 0.0
      legs:
        - {phase: join, duration: 8}
        - {phase: track, to: [10, 0, 10], speed: 2.0}
        - {phase: sweep, to: [25, 0, 10], speed: 2.0, amplitude: 3.0, period: 15.0}
        - {phase: hover, duration: 6}
"""
PLAN_OFFSET = 2.0  # bag time of mission time 0 [s]
SETTLE = 3.0  # recorded after the plan [s]
LAG = {"servo": 0.5, "model_following": 1.5}  # first-order lag of the synthetic agents [s]
GAIN = 2.0  # synthetic control: U = GAIN * (slot - position) on (z, -, x, y)
RELAY_WINDOW = (12.0, 16.0)  # quad2 on relay:quad1 [mission s]
STATION1_SILENT = (20.0, 26.0)  # station 1 sends nothing [mission s]
COVER_WINDOW = (22.0, 27.0)  # station 2 covers formation 1 [mission s]
RESUME_AFTER = 0.2  # station 1 resumes this long after station 2 hands back [s]


def build_plan_run(path: Path, mission_file: Path, *, odom_hz: float = 20.0,
                   control_hz: float = 20.0, status_hz: float = 10.0, uplink_hz: float = 10.0,
                   relay_hz: float = 0.0, failover: bool = True) -> Path:
    """A run that flies ``mission_file``; returns the bag folder.

    The mission file is copied into the bag folder as ``run_mission.py`` does. Agents
    follow their slots through a first-order lag (servo 0.5 s, model following 1.5 s),
    at rates far below a real run's to stay fast. With ``failover``: quad2 on a relay
    (:data:`RELAY_WINDOW`), station 1 silent while station 2 covers formation 1
    (:data:`STATION1_SILENT`, :data:`COVER_WINDOW`).
    """
    mission = load_mission(mission_file)
    end = mission.duration + SETTLE
    b = SyntheticBag()
    s1, s2 = "formation1/ground_station", "formation2/ground_station"

    def station_of(formation: int, tau: float) -> str | None:
        if formation == 2 or not failover:
            return f"formation{formation}/ground_station"
        if STATION1_SILENT[0] <= tau < COVER_WINDOW[0]:
            return None
        if COVER_WINDOW[0] <= tau < COVER_WINDOW[1]:
            return s2
        return s1

    trajectories = {f.id: VirtualLeaderTrajectory(f) for f in mission.formations}
    for tau in np.arange(-PLAN_OFFSET, end, 0.1):
        mt = max(float(tau), 0.0)
        for f in mission.formation_ids:
            vl = trajectories[f].sample(mt)
            phase = "waiting" if tau < 0 else vl.phase
            covering = [f]
            if f == 1 and failover and STATION1_SILENT[0] <= tau < STATION1_SILENT[1]:
                continue
            if (f == 1 and failover
                    and STATION1_SILENT[1] <= tau < COVER_WINDOW[1] + RESUME_AFTER):
                covering = []
            if f == 2 and failover and COVER_WINDOW[0] <= tau < COVER_WINDOW[1]:
                covering = [1, 2]
            b.heartbeat(f, float(tau) + PLAN_OFFSET, covering=covering, phase=phase,
                        mission_time=mt, altitude=float(vl.position[2]))

    for formation in mission.formations:
        traj = trajectories[formation.id]
        lag = LAG[formation.scheme]
        t_odom = np.arange(-PLAN_OFFSET + 0.5, end, 1.0 / odom_hz)
        vl = traj.sample_many(np.maximum(t_odom, 0.0))
        t_up = np.arange(0.0, end, 1.0 / uplink_hz)
        vl_up = traj.sample_many(t_up)
        phases = [traj.sample(float(t)).phase for t in t_up]
        for tau, p in zip(t_up, vl_up):
            b.leader(formation.id, float(tau) + PLAN_OFFSET, p)
        for agent in formation.agents:
            offset = np.asarray(agent.offset)
            slot = vl + offset
            position = np.empty_like(slot)
            reference = np.empty_like(slot)
            p = np.asarray(agent.initial_position, dtype=float)
            r = p.copy()
            dt = 1.0 / odom_hz
            for k, tau in enumerate(t_odom):
                if tau >= 0:
                    target = slot[k]
                    r = r + (target - r) * (1 - math.exp(-dt / lag))
                    followed = r if formation.scheme == "model_following" else target
                    p = p + (followed - p) * (1 - math.exp(-dt / lag))
                position[k], reference[k] = p, r
                b.odom(formation.id, agent.id, float(tau) + PLAN_OFFSET, p, delay=0.003)
            for seq, (tau, v, phase) in enumerate(zip(t_up, vl_up, phases)):
                station = station_of(formation.id, float(tau))
                if station is not None and not (failover and agent.id == 2
                                                and RELAY_WINDOW[0] <= tau < RELAY_WINDOW[1]):
                    b.uplink(formation.id, agent.id, float(tau) + PLAN_OFFSET,
                             mission_time=float(tau), phase=phase, position=v, station=station,
                             seq=seq, delay=0.002)
            if relay_hz:
                for tau in np.arange(0.0, end, 1.0 / relay_hz):
                    sent = float(tau) + PLAN_OFFSET
                    relay = b.types["qf_interfaces/msg/CommandRelay"](
                        header=b.header(sent), relayed_by=agent.id,
                        relayer_position=b.point((0, 0, 0)),
                        command=b.command(formation.id, sent, mission_time=float(tau),
                                          phase="track", position=(0, 0, 0), station=s1, seq=0),
                        relayer_signature=b.signature("qf_interfaces/msg/CommandRelay",
                                                      "relayer_signature"))
                    b.add(f"/formation{formation.id}/quad{agent.id}/relay",
                          "qf_interfaces/msg/CommandRelay", sent + 0.004, relay)
            for tau in np.arange(0.0, end, 1.0 / control_hz):
                k = min(int(np.searchsorted(t_odom, tau)), len(t_odom) - 1)
                e = slot[k] - position[k]
                b.control(formation.id, agent.id, float(tau) + PLAN_OFFSET + 0.001,
                          (GAIN * e[2], 0.0, GAIN * e[0], GAIN * e[1]))
            for tau in np.arange(-1.0, end, 1.0 / status_hz):
                k = min(int(np.searchsorted(t_odom, tau)), len(t_odom) - 1)
                mt = max(float(tau), 0.0)
                station = station_of(formation.id, float(tau))
                source = "ground_station"
                if tau < 0:
                    source, station = "none", ""
                elif failover and agent.id == 2 and RELAY_WINDOW[0] <= tau < RELAY_WINDOW[1]:
                    source = "relay:quad1"
                elif station is None:
                    source, station = "none", ""
                commanded = source != "none"
                b.status(formation.id, agent.id, float(tau) + PLAN_OFFSET,
                         scheme=formation.scheme, source=source,
                         mode="waiting" if tau < 0 else "tracking" if commanded else "holding",
                         station=station or "", phase=traj.sample(mt).phase if commanded else "",
                         command_age=0.02 if commanded else math.nan, commanded=slot[k],
                         position=position[k], reference=reference[k])
    b.write(path)
    shutil.copyfile(mission_file, path / "mission.yaml")
    return path
