"""Metrics of a recorded qf run (paper, Section 4), computed from numpy arrays.

Two layers:

* pure functions on arrays (:func:`step_metrics`, :func:`error_stats`,
  :func:`control_energy`, :func:`min_pairwise_distance`, :func:`altitude_separation`,
  :func:`source_switches`, :func:`covering_changes`, ...), with no ROS and no
  plotting, so they are tested against closed-form answers;
* :func:`load_run`, which reads a bag once (``qf_bag.reader``, only the topics
  the analysis needs) into :class:`RunData`, and :func:`run_metrics`, which applies
  the functions to a run and returns a JSON-ready dict (the schema is in the
  docstring of :func:`run_metrics`; ``tools/analyze_bag.py`` writes it as ``metrics.json``).

Times
-----
Every time in :class:`RunData` is in seconds since the bag's first message
(``RunData.start_ns``, recorder clock). Odometry and agent status use their
header stamps (when the state was valid; the plant and agents stamp with the
same clock the recorder uses), everything else its receive time in the bag.
Mission time [s] of formation F is ``t - RunData.clocks[F].offset``; the offset
comes from the uplink commands (stamp and ``mission_time`` are both set by the
issuing station, so the offset is exact up to the station's own jitter).

Units and frames: positions in metres in the ``world`` frame (ENU, z up); the
control vector U = (u - m g [N], tau_yaw, tau_pitch, tau_roll [rad/s^2]) is of
mixed units, so ``||U||`` and ``int ||U||^2 dt`` are too (as in the paper's Fig. 8).
"""

from __future__ import annotations

import contextlib
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from qf_bag.errors import BagError
from qf_bag.reader import read_messages, topics

FloatArray = npt.NDArray[np.float64]
StrArray = npt.NDArray[np.object_]

RISE_LOW = 0.10
"""Start of the rise, as a fraction of the command change."""
RISE_HIGH = 0.90
"""End of the rise, as a fraction of the command change."""
SETTLING_BAND = 0.02
"""Settling band around the final value, as a fraction of the command change."""
MIN_STEP = 0.5
"""Smallest command change on one axis that gets step metrics [m]."""
ALIGN_DT = 0.05
"""Step of the common time grid for time-aligned positions and altitudes [s]."""
AXES = ("x", "y", "z")
"""World axes, in the column order of every (N, 3) array."""
IN_FLIGHT_ALTITUDE = 1.0
"""Height above which an agent counts as flying for the in-flight minimum distance [m; world z]."""
OVERLAP_DT = 0.25
"""Step of the grid on which footprint overlap is tested [s] (a hull per formation per step)."""
DEFAULT_FOOTPRINT_MARGIN = 5.0
"""Footprint margin when the mission is unknown [m] (the shipped missions' value)."""
UNCOMMANDED_MODES = ("waiting",)
"""Agent modes without a command: their formation error means nothing."""
NO_SOURCE = "none"
"""``AgentStatus.command_source`` when the agent has no command."""
MISSION_MANIFEST = "mission.yaml"
"""Copy of the mission file that ``tools/run_mission.py`` puts in the bag folder."""
STATION_IDLE_PHASES = ("waiting", "ready", "standby", "")
"""Station phases in which its ``mission_time`` does not run."""

_QUAD_TOPIC = re.compile(r"^/formation(\d+)/quad(\d+)/(odom|control|status|uplink)$")
_STATION_TOPIC = re.compile(r"^/formation(\d+)/ground_station/status$")
_LEADER_TOPIC = re.compile(r"^/formation(\d+)/virtual_leader$")


# --------------------------------------------------------------------------
# Run data
# --------------------------------------------------------------------------

def _empty(*shape: int) -> FloatArray:
    return np.zeros((0, *shape), dtype=float) if shape else np.zeros(0, dtype=float)


def _strings(values: Sequence[str] = ()) -> StrArray:
    out = np.empty(len(values), dtype=object)
    out[:] = list(values)
    return out


@dataclass
class OdomSeries:
    """Odometry of one quadcopter, sorted by ``t``.

    :ivar t: header stamp [s since bag start], shape (N,).
    :ivar receive_t: receive time in the bag [s since bag start], shape (N,).
    :ivar position: position [m; world frame], shape (N, 3).
    """

    t: FloatArray = field(default_factory=_empty)
    receive_t: FloatArray = field(default_factory=_empty)
    position: FloatArray = field(default_factory=lambda: _empty(3))


@dataclass
class ControlSeries:
    """Control vectors sent by one agent, in receive order.

    :ivar t: receive time [s since bag start], shape (M,).
    :ivar u: U = (thrust u - m g [N], tau_yaw, tau_pitch, tau_roll [rad/s^2]), shape (M, 4).
    """

    t: FloatArray = field(default_factory=_empty)
    u: FloatArray = field(default_factory=lambda: _empty(4))

    @property
    def norm(self) -> FloatArray:
        """``||U||_2`` per sample (mixed units), shape (M,)."""
        return np.linalg.norm(self.u, axis=1) if len(self.u) else _empty()


@dataclass
class StatusSeries:
    """``AgentStatus`` of one agent, sorted by ``t``; string fields are object arrays.

    :ivar t: header stamp [s since bag start], shape (K,).
    :ivar mode: ``waiting|tracking|holding|landing|landed``.
    :ivar source: ``command_source``: ``ground_station``, ``relay:quadN``, ``none``.
    :ivar station: station named in the command in use ('' when none).
    :ivar phase: phase of the command in use ('' when none).
    :ivar command_age: age of the command in use [s] (NaN when none).
    :ivar commanded: commanded slot, VL + offset [m; world], (K, 3).
    :ivar reference: y_r, what the controller tracks [m; world], (K, 3).
    :ivar position: measured position [m; world], (K, 3).
    :ivar tracking_error: y_q - y_r [m], (K, 3).
    :ivar formation_error: position - commanded slot [m], (K, 3).
    :ivar control_effort: ``||U||`` of the latest control (mixed units), (K,).
    :ivar nearest_distance: distance to the nearest heard neighbour [m] (NaN: none), (K,).
    """

    t: FloatArray = field(default_factory=_empty)
    mode: StrArray = field(default_factory=_strings)
    source: StrArray = field(default_factory=_strings)
    station: StrArray = field(default_factory=_strings)
    phase: StrArray = field(default_factory=_strings)
    command_age: FloatArray = field(default_factory=_empty)
    commanded: FloatArray = field(default_factory=lambda: _empty(3))
    reference: FloatArray = field(default_factory=lambda: _empty(3))
    position: FloatArray = field(default_factory=lambda: _empty(3))
    tracking_error: FloatArray = field(default_factory=lambda: _empty(3))
    formation_error: FloatArray = field(default_factory=lambda: _empty(3))
    control_effort: FloatArray = field(default_factory=_empty)
    nearest_distance: FloatArray = field(default_factory=_empty)


@dataclass
class UplinkSeries:
    """``VirtualLeaderCommand`` received on one quadcopter's uplink, in receive order.

    :ivar t: receive time [s since bag start], (J,).
    :ivar stamp: header stamp (station clock) [s since bag start], (J,).
    :ivar mission_time: mission time of the command [s], (J,).
    :ivar seq: sequence number of the issuing station, (J,) int.
    :ivar phase: mission phase, object array.
    :ivar station: issuing station, object array.
    :ivar position: VL position [m; world], (J, 3).
    """

    t: FloatArray = field(default_factory=_empty)
    stamp: FloatArray = field(default_factory=_empty)
    mission_time: FloatArray = field(default_factory=_empty)
    seq: npt.NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    phase: StrArray = field(default_factory=_strings)
    station: StrArray = field(default_factory=_strings)
    position: FloatArray = field(default_factory=lambda: _empty(3))


@dataclass
class QuadData:
    """Everything recorded about one quadcopter.

    :ivar agent: global quadcopter number.
    :ivar formation: its formation (from the topic names).
    :ivar scheme: ``servo`` or ``model_following`` (from status, else the mission; '' if unknown).
    """

    agent: int
    formation: int
    scheme: str = ""
    odom: OdomSeries = field(default_factory=OdomSeries)
    control: ControlSeries = field(default_factory=ControlSeries)
    status: StatusSeries = field(default_factory=StatusSeries)
    uplink: UplinkSeries = field(default_factory=UplinkSeries)


@dataclass
class StationData:
    """Heartbeats (``GroundStationStatus``) of the station owning ``formation``.

    :ivar t: receive time [s since bag start], (H,).
    :ivar name: station name, e.g. ``formation1/ground_station``.
    :ivar covering: formations commanded, one tuple per heartbeat.
    :ivar covering_mission_time: mission time of each covered formation [s], one tuple per heartbeat.
    :ivar phase: phase of its own formation, object array.
    :ivar mission_time: its own formation's mission time [s], (H,).
    :ivar commanded_altitude: VL altitude it commands for its own formation [m], (H,).
    :ivar altitude_hold: true while it holds altitude for the height separation, (H,) bool.
    :ivar note: one line on what it does, object array.
    """

    formation: int
    name: str = ""
    t: FloatArray = field(default_factory=_empty)
    covering: list[tuple[int, ...]] = field(default_factory=list)
    covering_mission_time: list[tuple[float, ...]] = field(default_factory=list)
    phase: StrArray = field(default_factory=_strings)
    mission_time: FloatArray = field(default_factory=_empty)
    commanded_altitude: FloatArray = field(default_factory=_empty)
    altitude_hold: npt.NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    note: StrArray = field(default_factory=_strings)


@dataclass
class LeaderSeries:
    """``/formation{F}/virtual_leader`` poses.

    :ivar t: receive time [s since bag start], (V,).
    :ivar position: VL position [m; world], (V, 3).
    """

    t: FloatArray = field(default_factory=_empty)
    position: FloatArray = field(default_factory=lambda: _empty(3))


@dataclass(frozen=True)
class MissionClock:
    """Mission time of one formation: ``mission = t - offset``.

    :ivar offset: bag time at mission time 0 [s since bag start].
    :ivar spread: largest deviation of one sample from the offset [s] (jitter, pauses).
    :ivar samples: how many samples the offset came from (0: assumed, offset = 0).
    """

    offset: float
    spread: float = 0.0
    samples: int = 0

    def to_mission(self, t: FloatArray | float) -> Any:
        """Bag time [s since bag start] to mission time [s]."""
        return np.asarray(t, dtype=float) - self.offset


@dataclass(frozen=True)
class LegSpec:
    """One leg as the metrics see it (mission time).

    :ivar index: position in the plan (0: join).
    :ivar phase: join, track, sweep or hover.
    :ivar start: mission time the leg begins [s].
    :ivar end: mission time the leg ends [s].
    :ivar moves: per axis x, y, z: whether the command moves on that axis during the leg.
    """

    index: int
    phase: str
    start: float
    end: float
    moves: tuple[bool, bool, bool]


@dataclass(frozen=True)
class PhaseSegment:
    """A stretch of mission time with one phase, [start, end) [s]."""

    phase: str
    start: float
    end: float


@dataclass
class RunData:
    """A recorded run as arrays (see the module docstring for the time base).

    :ivar path: the bag folder.
    :ivar start_ns: receive time of the bag's first message [ns since epoch]; t = 0.
    :ivar duration: bag duration [s].
    :ivar topic_counts: topic -> (type, message count) of every topic in the bag.
    :ivar topic_stats: topic -> (count, mean rate [Hz], largest gap [s]) of the topics read.
    :ivar quads: agent -> its data.
    :ivar stations: formation -> heartbeats of the formation's own station.
    :ivar leaders: formation -> virtual-leader poses.
    :ivar clocks: formation -> mission clock.
    :ivar mission: the mission copied into the bag folder, or ``None``.
    :ivar mission_note: why there is no mission ('' when there is one).
    """

    path: Path
    start_ns: int
    duration: float
    topic_counts: dict[str, tuple[str, int]]
    topic_stats: dict[str, tuple[int, float, float]]
    quads: dict[int, QuadData]
    stations: dict[int, StationData]
    leaders: dict[int, LeaderSeries]
    clocks: dict[int, MissionClock]
    mission: Any = None
    mission_note: str = ""

    @property
    def formations(self) -> list[int]:
        """Formation numbers present in the run, sorted."""
        return sorted({q.formation for q in self.quads.values()} | set(self.stations) | set(self.leaders))

    def agents_of(self, formation: int) -> list[int]:
        """Agents of ``formation``, sorted."""
        return sorted(a for a, q in self.quads.items() if q.formation == formation)

    def scheme_of(self, formation: int) -> str:
        """Control scheme of ``formation`` ('' when unknown)."""
        for agent in self.agents_of(formation):
            if self.quads[agent].scheme:
                return self.quads[agent].scheme
        return ""

    def mission_time(self, formation: int, t: FloatArray | float) -> Any:
        """Bag time [s since bag start] to the mission time [s] of ``formation``."""
        return self.clocks.get(formation, MissionClock(0.0)).to_mission(t)


# --------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------

def _point(p: Any) -> tuple[float, float, float]:
    return (float(p.x), float(p.y), float(p.z))


def _stamp_ns(msg: Any, fallback_ns: int) -> int:
    stamp = msg.header.stamp
    ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    return ns if ns > 0 else fallback_ns


def _sorted(t: list[float], *columns: list[Any]) -> tuple[FloatArray, list[npt.NDArray[Any]]]:
    times = np.asarray(t, dtype=float)
    order = np.argsort(times, kind="stable")
    out: list[npt.NDArray[Any]] = []
    for column in columns:
        if column and isinstance(column[0], str):
            out.append(_strings(column)[order])
        else:
            out.append(np.asarray(column, dtype=float)[order] if column else np.zeros((0,)))
    return times[order], out


def _as3(values: npt.NDArray[Any]) -> FloatArray:
    return np.asarray(values, dtype=float).reshape(-1, 3)


def estimate_mission_clock(t: FloatArray, mission_time: FloatArray) -> MissionClock:
    """The mission clock from pairs (bag time [s], mission time [s]) of the same instant.

    The offset is the median of ``t - mission_time`` (robust to a few late samples).
    """
    t = np.asarray(t, dtype=float)
    mission_time = np.asarray(mission_time, dtype=float)
    ok = np.isfinite(t) & np.isfinite(mission_time)
    if not np.any(ok):
        return MissionClock(0.0)
    residual = t[ok] - mission_time[ok]
    offset = float(np.median(residual))
    return MissionClock(offset, float(np.max(np.abs(residual - offset))), int(np.count_nonzero(ok)))


def _topic_stats(times: Mapping[str, list[float]]) -> dict[str, tuple[int, float, float]]:
    stats: dict[str, tuple[int, float, float]] = {}
    for topic, t in times.items():
        a = np.asarray(t, dtype=float)
        span = float(a[-1] - a[0]) if len(a) > 1 else 0.0
        rate = (len(a) - 1) / span if span > 0 else math.nan
        gap = float(np.max(np.diff(a))) if len(a) > 1 else math.nan
        stats[topic] = (len(a), rate, gap)
    return stats


def load_run(bag: Path) -> RunData:
    """Read the bag folder ``bag`` once into :class:`RunData`.

    Reads odometry, control, status and uplink of every quadcopter, the station
    heartbeats and the virtual leaders; relays are not read (not needed, and a
    fifth of the messages). The mission is read from ``mission.yaml`` in the folder
    when present (``tools/run_mission.py`` copies it there).

    :raises BagError: when ``bag`` is not a readable rosbag2 bag.
    """
    bag = Path(bag)
    if not bag.is_dir():
        raise BagError(f"{bag}: no such bag folder")
    try:
        counts = _metadata_topics(bag)
    except BagError:
        raise
    except Exception as error:  # rosbags raises several kinds for a broken bag
        raise BagError(f"{bag}: cannot read the bag: {error}") from error
    wanted = [t for t in counts if _QUAD_TOPIC.match(t) or _STATION_TOPIC.match(t) or _LEADER_TOPIC.match(t)]

    start_ns: int | None = None
    end_ns = 0
    receive: dict[str, list[float]] = {t: [] for t in wanted}
    odom: dict[int, tuple[list[float], list[float], list[tuple[float, float, float]]]] = {}
    control: dict[int, tuple[list[float], list[tuple[float, float, float, float]]]] = {}
    status: dict[int, dict[str, list[Any]]] = {}
    uplink: dict[int, dict[str, list[Any]]] = {}
    station: dict[int, dict[str, list[Any]]] = {}
    leader: dict[int, tuple[list[float], list[tuple[float, float, float]]]] = {}
    formation_of: dict[int, int] = {}
    scheme: dict[int, str] = {}

    try:
        for item in read_messages(bag, wanted):
            if start_ns is None:
                start_ns = item.timestamp_ns
            end_ns = item.timestamp_ns
            t = (item.timestamp_ns - start_ns) * 1e-9
            receive[item.topic].append(t)
            msg = item.message
            quad = _QUAD_TOPIC.match(item.topic)
            if quad:
                formation, agent, leaf = int(quad.group(1)), int(quad.group(2)), quad.group(3)
                formation_of[agent] = formation
                if leaf == "odom":
                    ts, rs, ps = odom.setdefault(agent, ([], [], []))
                    ts.append((_stamp_ns(msg, item.timestamp_ns) - start_ns) * 1e-9)
                    rs.append(t)
                    ps.append(_point(msg.pose.pose.position))
                elif leaf == "control":
                    cts, us = control.setdefault(agent, ([], []))
                    cts.append(t)
                    us.append((float(msg.thrust), float(msg.tau_yaw), float(msg.tau_pitch), float(msg.tau_roll)))
                elif leaf == "status":
                    s = status.setdefault(agent, {k: [] for k in (
                        "t", "mode", "source", "station", "phase", "command_age", "commanded", "reference",
                        "position", "tracking_error", "formation_error", "control_effort", "nearest_distance")})
                    s["t"].append((_stamp_ns(msg, item.timestamp_ns) - start_ns) * 1e-9)
                    s["mode"].append(str(msg.mode))
                    s["source"].append(str(msg.command_source))
                    s["station"].append(str(msg.station))
                    s["phase"].append(str(msg.phase))
                    s["command_age"].append(float(msg.command_age))
                    s["commanded"].append(_point(msg.commanded_position))
                    s["reference"].append(_point(msg.reference))
                    s["position"].append(_point(msg.position))
                    s["tracking_error"].append(_point(msg.tracking_error))
                    s["formation_error"].append(_point(msg.formation_error))
                    s["control_effort"].append(float(msg.control_effort))
                    s["nearest_distance"].append(float(msg.nearest_neighbour_distance))
                    if msg.scheme:
                        scheme[agent] = str(msg.scheme)
                else:  # uplink
                    u = uplink.setdefault(agent, {k: [] for k in (
                        "t", "stamp", "mission_time", "seq", "phase", "station", "position")})
                    u["t"].append(t)
                    u["stamp"].append((_stamp_ns(msg, item.timestamp_ns) - start_ns) * 1e-9)
                    u["mission_time"].append(float(msg.mission_time))
                    u["seq"].append(int(msg.seq))
                    u["phase"].append(str(msg.phase))
                    u["station"].append(str(msg.station))
                    u["position"].append(_point(msg.position))
                continue
            st = _STATION_TOPIC.match(item.topic)
            if st:
                h = station.setdefault(int(st.group(1)), {k: [] for k in (
                    "t", "name", "covering", "covering_mission_time", "phase", "mission_time",
                    "commanded_altitude", "altitude_hold", "note")})
                h["t"].append(t)
                h["name"].append(str(msg.station))
                h["covering"].append(tuple(int(c) for c in msg.covering))
                h["covering_mission_time"].append(tuple(float(c) for c in msg.covering_mission_time))
                h["phase"].append(str(msg.phase))
                h["mission_time"].append(float(msg.mission_time))
                h["commanded_altitude"].append(float(msg.commanded_altitude))
                h["altitude_hold"].append(bool(msg.altitude_hold))
                h["note"].append(str(msg.note))
                continue
            vl = _LEADER_TOPIC.match(item.topic)
            if vl:
                lts, lps = leader.setdefault(int(vl.group(1)), ([], []))
                lts.append(t)
                lps.append(_point(msg.pose.position))
    except BagError:
        raise
    except Exception as error:
        raise BagError(f"{bag}: cannot read the bag: {error}") from error

    if start_ns is None:
        start_ns = 0
    mission, mission_note = _load_manifest(bag)

    quads: dict[int, QuadData] = {}
    for agent in sorted(formation_of):
        q = QuadData(agent, formation_of[agent], scheme.get(agent, ""))
        if not q.scheme and mission is not None:
            with contextlib.suppress(KeyError):
                q.scheme = mission.formation_of(agent).scheme
        if agent in odom:
            ts, rs, ps = odom[agent]
            t_sorted, (r_sorted, p_sorted) = _sorted(ts, rs, ps)
            q.odom = OdomSeries(t_sorted, r_sorted, _as3(p_sorted))
        if agent in control:
            cts, us = control[agent]
            q.control = ControlSeries(np.asarray(cts, dtype=float), np.asarray(us, dtype=float).reshape(-1, 4))
        if agent in status:
            s = status[agent]
            names = [k for k in s if k != "t"]
            t_sorted, cols = _sorted(s["t"], *(s[k] for k in names))
            c = dict(zip(names, cols))
            q.status = StatusSeries(
                t_sorted, c["mode"], c["source"], c["station"], c["phase"], c["command_age"],
                _as3(c["commanded"]), _as3(c["reference"]), _as3(c["position"]), _as3(c["tracking_error"]),
                _as3(c["formation_error"]), c["control_effort"], c["nearest_distance"])
        if agent in uplink:
            u = uplink[agent]
            q.uplink = UplinkSeries(
                np.asarray(u["t"], dtype=float), np.asarray(u["stamp"], dtype=float),
                np.asarray(u["mission_time"], dtype=float), np.asarray(u["seq"], dtype=np.int64),
                _strings(u["phase"]), _strings(u["station"]), _as3(np.asarray(u["position"], dtype=float)))
        quads[agent] = q

    stations: dict[int, StationData] = {}
    for formation, h in sorted(station.items()):
        stations[formation] = StationData(
            formation, h["name"][-1] if h["name"] else "", np.asarray(h["t"], dtype=float), h["covering"],
            h["covering_mission_time"], _strings(h["phase"]), np.asarray(h["mission_time"], dtype=float),
            np.asarray(h["commanded_altitude"], dtype=float), np.asarray(h["altitude_hold"], dtype=bool),
            _strings(h["note"]))
    leaders = {f: LeaderSeries(np.asarray(lt, dtype=float), _as3(np.asarray(lp, dtype=float)))
               for f, (lt, lp) in sorted(leader.items())}

    clocks: dict[int, MissionClock] = {}
    for formation in sorted({q.formation for q in quads.values()} | set(stations)):
        stamps = [quads[a].uplink.stamp for a in quads if quads[a].formation == formation]
        missions = [quads[a].uplink.mission_time for a in quads if quads[a].formation == formation]
        clock = estimate_mission_clock(np.concatenate(stamps) if stamps else _empty(),
                                       np.concatenate(missions) if missions else _empty())
        if clock.samples == 0 and formation in stations:
            s_ = stations[formation]
            running = np.array([p not in STATION_IDLE_PHASES for p in s_.phase], dtype=bool)
            clock = estimate_mission_clock(s_.t[running], s_.mission_time[running])
        clocks[formation] = clock
    known = [mc for mc in clocks.values() if mc.samples]
    if known:  # the stations start their mission clocks together (docs/mission-format.md)
        for formation in [f for f, mc in clocks.items() if mc.samples == 0]:
            clocks[formation] = MissionClock(known[0].offset, known[0].spread, 0)

    return RunData(
        path=bag, start_ns=start_ns, duration=(end_ns - start_ns) * 1e-9, topic_counts=counts,
        topic_stats=_topic_stats({k: v for k, v in receive.items() if v}), quads=quads,
        stations=stations, leaders=leaders, clocks=clocks, mission=mission, mission_note=mission_note)


def _metadata_topics(bag: Path) -> dict[str, tuple[str, int]]:
    """Topic -> (type, count) from ``metadata.yaml`` without opening the storage.

    Opening a bag with rosbags costs about half a second (it parses every embedded
    definition), so the topics are read from the metadata and the bag is opened once.
    Falls back to :func:`qf_bag.reader.topics` when the metadata is not as expected.
    """
    import yaml

    path = bag / "metadata.yaml"
    if not path.is_file():
        raise BagError(f"{bag}: not a rosbag2 bag (no metadata.yaml)")
    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    try:
        info = yaml.load(path.read_text(), Loader=loader)["rosbag2_bagfile_information"]
        found: dict[str, tuple[str, int]] = {}
        for e in info["topics_with_message_count"]:  # once per QoS: splits may differ
            name, count = str(e["topic_metadata"]["name"]), int(e["message_count"])
            found[name] = (str(e["topic_metadata"]["type"]), found.get(name, ("", 0))[1] + count)
        return found
    except (yaml.YAMLError, KeyError, TypeError, ValueError):
        return topics(bag)


def _load_manifest(bag: Path) -> tuple[Any, str]:
    path = bag / MISSION_MANIFEST
    if not path.is_file():
        return None, f"no {MISSION_MANIFEST} in the bag folder: legs taken from the recorded phases"
    try:
        from qf_ground_station.planner.mission import MissionError, load_mission
    except ImportError as error:  # analysis without the ground-station package
        return None, f"cannot import the mission loader ({error}): legs taken from the recorded phases"
    try:
        return load_mission(path), ""
    except MissionError as error:
        return None, f"{MISSION_MANIFEST} refused ({error}): legs taken from the recorded phases"


# --------------------------------------------------------------------------
# Step response
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class StepMetrics:
    """Step-response numbers of one axis, relative to a command change y0 -> y_final.

    :ivar rise_time: time from 10 % to 90 % of the change [s]; NaN when 90 % is never reached.
    :ivar overshoot: largest excursion past y_final [% of the change]; 0 when none.
    :ivar settling_time: time after the step from which the response stays within
        2 % of the change around y_final [s]; NaN when it has not settled by the end of the window.
    :ivar final_error: response minus y_final at the end of the window [m].
    """

    rise_time: float
    overshoot: float
    settling_time: float
    final_error: float


def _crossing(t: FloatArray, r: FloatArray, level: float) -> float:
    """First time the normalised response ``r`` reaches ``level`` (linear interpolation)."""
    above = np.nonzero(r >= level)[0]
    if len(above) == 0:
        return math.nan
    k = int(above[0])
    if k == 0 or r[k] == r[k - 1]:
        return float(t[k])
    return float(t[k - 1] + (level - r[k - 1]) * (t[k] - t[k - 1]) / (r[k] - r[k - 1]))


def step_metrics(t: FloatArray, y: FloatArray, t_step: float, y_initial: float, y_final: float,
                 t_end: float = math.inf, *, band: float = SETTLING_BAND) -> StepMetrics:
    """Rise time (10-90 %), overshoot [%] and settling time (``band``) of a response.

    The response is normalised as r = (y - y_initial) / (y_final - y_initial) over
    the samples with ``t_step <= t <= t_end``; crossings are interpolated linearly
    between samples. Times are in the same unit as ``t`` (s).

    :param t: sample times [s], increasing, shape (N,).
    :param y: response (e.g. position on one axis) [m], shape (N,).
    :param t_step: time of the command change [s].
    :param y_initial: value before the change [m].
    :param y_final: commanded value after the change [m]; must differ from ``y_initial``.
    :param t_end: end of the window [s] (the next command change on that axis).
    :param band: settling band as a fraction of the change.
    :raises ValueError: when the change is zero or the shapes differ.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError(f"expected t and y of the same shape (N,), found {t.shape} and {y.shape}")
    change = y_final - y_initial
    if change == 0 or not math.isfinite(change):
        raise ValueError(f"expected a finite non-zero command change, found {y_initial} -> {y_final}")
    window = (t >= t_step) & (t <= t_end) & np.isfinite(y)
    tw, yw = t[window], y[window]
    if len(tw) == 0:
        return StepMetrics(math.nan, math.nan, math.nan, math.nan)
    r = (yw - y_initial) / change
    t10 = _crossing(tw, r, RISE_LOW)
    t90 = _crossing(tw, r, RISE_HIGH)
    rise = t90 - t10 if math.isfinite(t90) and math.isfinite(t10) else math.nan
    overshoot = max(0.0, float(np.max(r)) - 1.0) * 100.0
    outside = np.nonzero(np.abs(r - 1.0) > band)[0]
    if len(outside) == 0:
        settling = 0.0
    elif int(outside[-1]) == len(r) - 1:
        settling = math.nan
    else:
        k = int(outside[-1])
        # interpolate where |r - 1| enters the band between samples k (out) and k+1 (in)
        level = 1.0 + band if r[k] > 1.0 else 1.0 - band
        frac = (level - r[k]) / (r[k + 1] - r[k]) if r[k + 1] != r[k] else 1.0
        settling = float(tw[k] + min(max(frac, 0.0), 1.0) * (tw[k + 1] - tw[k])) - t_step
    return StepMetrics(rise, overshoot, settling, float(yw[-1] - y_final))


@dataclass(frozen=True)
class LegStep:
    """Step metrics of one agent on one axis for the command change of one leg.

    :ivar t_step: mission time of the leg boundary [s].
    :ivar t_end: end of the window: the next leg that moves the axis, or the end of data [s].
    :ivar y_initial: command before the boundary (for join: the measured start position) [m].
    :ivar y_final: command after the leg, held until ``t_end`` [m].
    """

    agent: int
    formation: int
    scheme: str
    leg: int
    phase: str
    axis: str
    t_step: float
    t_end: float
    y_initial: float
    y_final: float
    metrics: StepMetrics


def _value_before(t: FloatArray, values: FloatArray, at: float) -> FloatArray:
    """The last sample strictly before ``at`` (the first sample when none is)."""
    k = int(np.searchsorted(t, at, side="left")) - 1
    return values[max(k, 0)]


def leg_steps(legs: Sequence[LegSpec], t_response: FloatArray, response: FloatArray,
              t_command: FloatArray, command: FloatArray, *, agent: int = 0, formation: int = 0,
              scheme: str = "", min_step: float = MIN_STEP) -> list[LegStep]:
    """Step metrics of every leg boundary and axis where the command changes by >= ``min_step``.

    The command is taken as left-continuous: the value before a boundary is the last
    command sample before it; the final value is the last sample before the next leg
    that moves the axis (the window's end), since the axis holds in between. For the
    join the initial value is the measured position at the boundary (the agents
    start wherever they are). Sweep legs get none (the command is not
    a step); for track legs the command is a ramp, so the rise time includes the
    ramp's own duration: the numbers compare the schemes on the same command.

    :param legs: the legs, in mission time, sorted.
    :param t_response: times of the response samples (mission time) [s], (N,).
    :param response: measured position [m; world], (N, 3).
    :param t_command: times of the command samples (mission time) [s], (K,).
    :param command: commanded slot [m; world], (K, 3).
    """
    out: list[LegStep] = []
    if len(t_response) == 0 or len(t_command) == 0:
        return out
    data_end = float(t_response[-1])
    for k, leg in enumerate(legs):
        if leg.phase == "sweep" or leg.start > data_end:
            continue
        before = (np.array([np.interp(leg.start, t_response, response[:, a]) for a in range(3)])
                  if leg.phase == "join" else _value_before(t_command, command, leg.start))
        for a, axis in enumerate(AXES):
            if leg.phase != "join" and not leg.moves[a]:
                continue
            t_end = next((later.start for later in legs[k + 1:] if later.moves[a]), math.inf)
            # the axis holds from the leg's end to t_end: the last command before t_end is
            # the final value, robust to a command that reaches the agent late
            final = _value_before(t_command, command, max(t_end, leg.end)) if math.isfinite(t_end) \
                else command[-1]
            if not abs(final[a] - before[a]) >= min_step:
                continue
            m = step_metrics(t_response, response[:, a], leg.start, float(before[a]), float(final[a]), t_end)
            out.append(LegStep(agent, formation, scheme, leg.index, leg.phase, axis, leg.start,
                               min(t_end, data_end), float(before[a]), float(final[a]), m))
    return out


def legs_from_plan(plan: Any, eps: float = 1e-9) -> list[LegSpec]:
    """:class:`LegSpec` of a mission's ``FormationPlan`` (``qf_ground_station.planner.mission``)."""
    legs = []
    for index, leg in enumerate(plan.legs):
        delta = np.abs(np.asarray(leg.end, dtype=float) - np.asarray(leg.start, dtype=float)) > eps
        if leg.phase == "sweep":
            delta[:2] = True  # the sinusoid is across the leg, in X-Y
        legs.append(LegSpec(index, leg.phase, float(leg.start_time), float(leg.end_time),
                            (bool(delta[0]), bool(delta[1]), bool(delta[2]))))
    return legs


def phase_segments(mission_time: FloatArray, phase: Sequence[str]) -> list[PhaseSegment]:
    """Contiguous stretches of one phase, from samples (mission time [s], phase).

    Samples are sorted by time first; a segment ends where the next one starts
    (the last one at its last sample). Empty phases are ignored.
    """
    mt = np.asarray(mission_time, dtype=float)
    order = np.argsort(mt, kind="stable")
    segments: list[PhaseSegment] = []
    current: str | None = None
    start = last = math.nan
    for k in order:
        p = str(phase[k])
        if not p:
            continue
        if p != current:
            if current is not None:
                segments.append(PhaseSegment(current, start, float(mt[k])))
            current, start = p, float(mt[k])
        last = float(mt[k])
    if current is not None:
        segments.append(PhaseSegment(current, start, last))
    return segments


def legs_from_segments(segments: Sequence[PhaseSegment], t_vl: FloatArray, vl: FloatArray,
                       min_step: float = MIN_STEP) -> list[LegSpec]:
    """Legs when the mission is unknown: one per phase segment (``done`` excluded).

    An axis moves when the VL moved on it by >= ``min_step`` from just before the
    segment (a step at the boundary counts) to its end.
    """
    legs = []
    for index, seg in enumerate(s for s in segments if s.phase != "done"):
        if len(t_vl):
            a = _value_before(t_vl, vl, seg.start)
            b = np.array([np.interp(seg.end, t_vl, vl[:, i]) for i in range(3)])
            moved = np.abs(b - a) >= min_step
        else:
            moved = np.zeros(3, dtype=bool)
        if seg.phase == "sweep":
            moved[:2] = True
        legs.append(LegSpec(index, seg.phase, seg.start, seg.end, (bool(moved[0]), bool(moved[1]), bool(moved[2]))))
    return legs


# --------------------------------------------------------------------------
# Errors, effort, distances
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class ErrorStats:
    """RMS and largest norm of a vector error over samples.

    :ivar rms: sqrt(mean ||e||^2) [m].
    :ivar max: max ||e|| [m].
    :ivar samples: number of samples used.
    """

    rms: float
    max: float
    samples: int


def error_stats(error: FloatArray) -> ErrorStats:
    """RMS and max of ``||e||_2`` over the finite rows of ``error`` (N, 3) [m]."""
    if len(error) == 0:
        return ErrorStats(math.nan, math.nan, 0)
    e = np.asarray(error, dtype=float).reshape(len(error), -1)
    e = e[np.all(np.isfinite(e), axis=1)]
    if len(e) == 0:
        return ErrorStats(math.nan, math.nan, 0)
    norm2 = np.sum(e * e, axis=1)
    return ErrorStats(float(np.sqrt(np.mean(norm2))), float(np.sqrt(np.max(norm2))), len(e))


def error_stats_by_phase(phase: Sequence[str], error: FloatArray,
                         mode: Sequence[str] | None = None) -> dict[str, ErrorStats]:
    """:func:`error_stats` per phase, in order of first appearance.

    Samples with an empty phase, or (when ``mode`` is given) a mode in
    :data:`UNCOMMANDED_MODES`, are left out.
    """
    phases = np.asarray(phase, dtype=object)
    keep = phases != ""
    if mode is not None:
        keep &= ~np.isin(np.asarray(mode, dtype=object), UNCOMMANDED_MODES)
    out: dict[str, ErrorStats] = {}
    for p in dict.fromkeys(phases[keep]):
        out[str(p)] = error_stats(np.asarray(error)[keep & (phases == p)])
    return out


def control_energy(t: FloatArray, u: FloatArray, t_from: float = -math.inf, t_to: float = math.inf) -> float:
    """``int ||U||^2 dt`` by the trapezoid rule over the samples in [t_from, t_to].

    :param t: sample times [s], increasing, (M,).
    :param u: control vectors, (M, n) (mixed units: N and rad/s^2, so the result is too).
    :return: the integral [unit^2 s]; 0 with fewer than two samples.
    """
    t = np.asarray(t, dtype=float)
    if len(t) < 2:
        return 0.0
    u = np.asarray(u, dtype=float).reshape(len(t), -1)
    keep = (t >= t_from) & (t <= t_to)
    t, u = t[keep], u[keep]
    if len(t) < 2:
        return 0.0
    sq = np.sum(u * u, axis=1)
    return float(np.sum(0.5 * (sq[1:] + sq[:-1]) * np.diff(t)))


def peak_norm(u: FloatArray) -> float:
    """Largest ``||U||_2`` of the rows of ``u`` (NaN when empty)."""
    u = np.asarray(u, dtype=float)
    return float(np.max(np.linalg.norm(u, axis=1))) if len(u) else math.nan


def time_grid(series: Iterable[FloatArray], dt: float = ALIGN_DT) -> FloatArray:
    """A grid of step ``dt`` [s] from the earliest to the latest sample of any series."""
    ts = [np.asarray(t, dtype=float) for t in series if len(t)]
    if not ts:
        return _empty()
    start = min(float(t[0]) for t in ts)
    end = max(float(t[-1]) for t in ts)
    grid: FloatArray = start + dt * np.arange(int(math.floor((end - start) / dt)) + 1, dtype=float)
    return grid


def resample(grid: FloatArray, t: FloatArray, values: FloatArray) -> FloatArray:
    """Linear interpolation of ``values`` (N, k) at ``grid``; NaN outside [t0, tN]."""
    values = np.asarray(values, dtype=float)
    width = values.shape[1] if values.ndim == 2 else 1
    out = np.full((len(grid), width), math.nan)
    if len(t) == 0:
        return out
    values = values.reshape(len(t), width)
    inside = (grid >= t[0]) & (grid <= t[-1])
    for j in range(values.shape[1]):
        out[inside, j] = np.interp(grid[inside], t, values[:, j])
    return out


@dataclass(frozen=True)
class MinDistance:
    """Closest approach of two agents on the aligned grid.

    :ivar distance: [m] (NaN when no two agents overlap in time).
    :ivar agents: the pair, lower number first (``None`` when NaN).
    :ivar t: grid time of the closest approach [s] (same time base as the input).
    :ivar per_pair: (a, b) -> closest distance of that pair [m].
    """

    distance: float
    agents: tuple[int, int] | None
    t: float
    per_pair: dict[tuple[int, int], float]


def min_pairwise_distance(positions: Mapping[int, tuple[FloatArray, FloatArray]],
                          dt: float = ALIGN_DT, min_altitude: float | None = None) -> MinDistance:
    """Minimum distance between any two agents, positions time-aligned on a ``dt`` grid.

    :param positions: agent -> (t [s], position (N, 3) [m]).
    :param min_altitude: when given, only instants with both agents at least this high [m; world z]
        count (in flight, not parked on the ground).
    """
    agents = sorted(a for a, (t, _) in positions.items() if len(t))
    grid = time_grid((positions[a][0] for a in agents), dt)
    aligned = {a: resample(grid, *positions[a]) for a in agents}
    best, pair, when = math.inf, None, math.nan
    per_pair: dict[tuple[int, int], float] = {}
    for i, a in enumerate(agents):
        for b in agents[i + 1:]:
            d = np.linalg.norm(aligned[a] - aligned[b], axis=1)
            ok = np.isfinite(d)
            if min_altitude is not None:
                ok &= (aligned[a][:, 2] >= min_altitude) & (aligned[b][:, 2] >= min_altitude)
            if not np.any(ok):
                continue
            k = int(np.nanargmin(np.where(ok, d, np.inf)))
            per_pair[(a, b)] = float(d[k])
            if d[k] < best:
                best, pair, when = float(d[k]), (a, b), float(grid[k])
    return MinDistance(best if pair else math.nan, pair, when, per_pair)


@dataclass(frozen=True)
class AltitudeSeparation:
    """Vertical gap between two formations' virtual leaders over time.

    :ivar t: grid [s], (G,). :ivar gap: z_a - z_b [m], (G,) (NaN where one is unknown).
    :ivar min_abs: min |gap| [m]; :ivar t_min: when [s]; :ivar mean_abs: mean |gap| [m].
    """

    formations: tuple[int, int]
    t: FloatArray
    gap: FloatArray
    min_abs: float
    t_min: float
    mean_abs: float


def altitude_separation(formations: tuple[int, int], t_a: FloatArray, z_a: FloatArray,
                        t_b: FloatArray, z_b: FloatArray, dt: float = ALIGN_DT) -> AltitudeSeparation:
    """z_a - z_b on a common ``dt`` grid [m], from two altitude series (t [s], z [m])."""
    grid = time_grid([t_a, t_b], dt)
    gap = resample(grid, t_a, z_a)[:, 0] - resample(grid, t_b, z_b)[:, 0]
    ok = np.isfinite(gap)
    if not np.any(ok):
        return AltitudeSeparation(formations, grid, gap, math.nan, math.nan, math.nan)
    k = int(np.argmin(np.where(ok, np.abs(gap), np.inf)))
    return AltitudeSeparation(formations, grid, gap, float(abs(gap[k])), float(grid[k]),
                              float(np.mean(np.abs(gap[ok]))))


def formations_overlap(positions_a: Sequence[FloatArray], positions_b: Sequence[FloatArray],
                       margin: float) -> npt.NDArray[np.bool_]:
    """Per grid time, whether two formations' footprints overlap horizontally.

    A footprint is the convex hull in X-Y of the formation's measured positions,
    grown by ``margin`` (``qf_ground_station.planner.separation``, the same rule as
    the plan checks); agents without a position at that time are left out.

    :param positions_a: one (G, 3) array per agent of the first formation [m], NaN where unknown.
    :param positions_b: the same for the second formation.
    :param margin: footprint margin [m].
    :return: (G,) booleans; False where a formation has no known position.
    """
    from qf_ground_station.planner.separation import footprint, footprints_overlap

    a = np.stack(positions_a, axis=1) if positions_a else np.zeros((0, 0, 3))
    b = np.stack(positions_b, axis=1) if positions_b else np.zeros((0, 0, 3))
    out = np.zeros(min(len(a), len(b)), dtype=bool)
    for k in range(len(out)):
        pa, pb = a[k][np.all(np.isfinite(a[k]), axis=1)], b[k][np.all(np.isfinite(b[k]), axis=1)]
        if len(pa) and len(pb):
            out[k] = footprints_overlap(footprint(np.zeros(3), pa, margin), footprint(np.zeros(3), pb, margin))
    return out


# --------------------------------------------------------------------------
# Failover
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class SourceSwitch:
    """A change of an agent's command source or commanding station.

    :ivar t: time of the first status with the new source [s].
    :ivar kind: ``first_command`` (from ``none`` before any command) or ``failover``.
    :ivar delay: t minus the receive time of the last command in use before the switch
        (``t_prev - command_age_prev`` of the last status with the old source) [s];
        NaN when the old source had no command. Resolution: one status period.
    :ivar uplink_silence: t minus the last uplink message recorded before the switch [s],
        for switches away from ``ground_station`` (NaN otherwise or when unknown).
    """

    agent: int
    t: float
    from_source: str
    to_source: str
    from_station: str
    to_station: str
    kind: str
    delay: float
    uplink_silence: float = math.nan


def source_switches(t: FloatArray, source: Sequence[str], station: Sequence[str], command_age: FloatArray,
                    *, agent: int = 0, uplink_t: FloatArray | None = None) -> list[SourceSwitch]:
    """Every change of (command_source, station) in an agent's status series.

    :param t: status times [s], sorted, (K,).
    :param source: ``command_source`` per status.
    :param station: ``station`` per status.
    :param command_age: ``command_age`` per status [s].
    :param uplink_t: times of the agent's recorded uplink messages [s], to measure the silence.
    """
    out: list[SourceSwitch] = []
    commanded = False
    for k in range(len(t)):
        if k == 0:
            commanded = source[0] != NO_SOURCE
            continue
        if source[k] == source[k - 1] and station[k] == station[k - 1]:
            continue
        kind = "failover" if commanded else "first_command"
        age = float(command_age[k - 1])
        delay = float(t[k] - (t[k - 1] - age)) if source[k - 1] != NO_SOURCE and math.isfinite(age) else math.nan
        silence = math.nan
        if uplink_t is not None and len(uplink_t) and source[k - 1] == "ground_station":
            j = int(np.searchsorted(uplink_t, t[k], side="left")) - 1
            if j >= 0:
                silence = float(t[k] - uplink_t[j])
        out.append(SourceSwitch(agent, float(t[k]), str(source[k - 1]), str(source[k]), str(station[k - 1]),
                                str(station[k]), kind, delay, silence))
        commanded = commanded or source[k] != NO_SOURCE
    return out


@dataclass(frozen=True)
class CoveringChange:
    """A change in what a station commands, from its heartbeats.

    :ivar formation: the station's own formation.
    :ivar t: time of the first heartbeat with the new covering [s].
    :ivar kind: ``start`` (own formation, first time), ``takeover`` (a peer's formation
        added), ``handback`` (a peer's formation removed), ``suspend`` (own removed),
        ``resume`` (own added again).
    :ivar peer_silence: for a takeover, t minus the last heartbeat of the peer's station
        before it [s] (NaN when unknown).
    """

    formation: int
    t: float
    before: tuple[int, ...]
    after: tuple[int, ...]
    kind: str
    formations: tuple[int, ...]
    note: str
    peer_silence: float = math.nan


def covering_changes(formation: int, t: FloatArray, covering: Sequence[tuple[int, ...]],
                     notes: Sequence[str] = (),
                     peer_heartbeats: Mapping[int, FloatArray] | None = None) -> list[CoveringChange]:
    """The covering changes of the station of ``formation``, one entry per added/removed kind.

    :param t: heartbeat times [s], sorted.
    :param covering: covered formations per heartbeat.
    :param notes: heartbeat notes (the note of the changing heartbeat is kept).
    :param peer_heartbeats: formation -> heartbeat times of that formation's own station [s].
    """
    out: list[CoveringChange] = []
    had_own = False
    previous: tuple[int, ...] = ()
    for k in range(len(t)):
        now = tuple(sorted(covering[k]))
        if k > 0 and now == previous:
            continue
        added, removed = set(now) - set(previous), set(previous) - set(now)
        note = str(notes[k]) if k < len(notes) else ""
        groups: list[tuple[str, tuple[int, ...]]] = []
        if formation in added:
            groups.append(("resume" if had_own else "start", (formation,)))
        if formation in removed:
            groups.append(("suspend", (formation,)))
        if added - {formation}:
            groups.append(("takeover", tuple(sorted(added - {formation}))))
        if removed - {formation}:
            groups.append(("handback", tuple(sorted(removed - {formation}))))
        for kind, which in groups:
            silence = math.nan
            if kind == "takeover" and peer_heartbeats:
                beats = peer_heartbeats.get(which[0])
                if beats is not None and len(beats):
                    j = int(np.searchsorted(beats, t[k], side="left")) - 1
                    if j >= 0:
                        silence = float(t[k] - beats[j])
            out.append(CoveringChange(formation, float(t[k]), previous, now, kind, which, note, silence))
        had_own = had_own or formation in now
        previous = now
    return out


def is_failover(changes: Iterable[CoveringChange], switches: Iterable[SourceSwitch]) -> bool:
    """True when the run had a source change after the first command, or a station change but the start."""
    return any(s.kind == "failover" for s in switches) or any(c.kind != "start" for c in changes)


# --------------------------------------------------------------------------
# The whole run
# --------------------------------------------------------------------------

def _num(x: float) -> float | None:
    """A JSON number: NaN and inf become null."""
    return float(x) if x is not None and math.isfinite(x) else None


def _clean(obj: Any) -> Any:
    if isinstance(obj, float):
        return _num(obj)
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.generic):
        return _clean(obj.item())
    return obj


def formation_legs(run: RunData, formation: int) -> tuple[list[LegSpec], str]:
    """The legs of ``formation`` and where they came from (``mission`` or ``phases``)."""
    if run.mission is not None:
        try:
            return legs_from_plan(run.mission.formation(formation)), "mission"
        except KeyError:
            pass
    segments = formation_phases(run, formation)
    t_vl, vl = formation_commands(run, formation)
    return legs_from_segments(segments, t_vl, vl), "phases"


def formation_commands(run: RunData, formation: int) -> tuple[FloatArray, FloatArray]:
    """The formation's VL commands as received on its uplinks: (mission time [s], VL (J, 3) [m]), sorted."""
    series = [run.quads[a].uplink for a in run.agents_of(formation)]
    if not any(len(s.t) for s in series):
        return _empty(), _empty(3)
    mt = np.concatenate([s.mission_time for s in series])
    pos = np.concatenate([s.position for s in series])
    order = np.argsort(mt, kind="stable")
    return mt[order], pos[order]


def formation_phases(run: RunData, formation: int) -> list[PhaseSegment]:
    """Phase segments of ``formation`` in mission time, from its uplinks (else its agents' status)."""
    series = [run.quads[a].uplink for a in run.agents_of(formation)]
    if any(len(s.t) for s in series):
        mt = np.concatenate([s.mission_time for s in series])
        phases = list(np.concatenate([s.phase for s in series]))
        return phase_segments(mt, phases)
    statuses = [run.quads[a].status for a in run.agents_of(formation)]
    if any(len(s.t) for s in statuses):
        mt = run.mission_time(formation, np.concatenate([s.t for s in statuses]))
        return phase_segments(mt, list(np.concatenate([s.phase for s in statuses])))
    return []


def all_switches(run: RunData) -> list[SourceSwitch]:
    """:func:`source_switches` of every agent, by time (times in bag time [s])."""
    out: list[SourceSwitch] = []
    for agent, q in sorted(run.quads.items()):
        s = q.status
        out += source_switches(s.t, list(s.source), list(s.station), s.command_age, agent=agent,
                               uplink_t=q.uplink.t if len(q.uplink.t) else None)
    return sorted(out, key=lambda x: x.t)


def all_covering_changes(run: RunData) -> list[CoveringChange]:
    """:func:`covering_changes` of every station, by time (bag time [s])."""
    beats = {f: s.t for f, s in run.stations.items()}
    out: list[CoveringChange] = []
    for formation, s in sorted(run.stations.items()):
        out += covering_changes(formation, s.t, s.covering, list(s.note), beats)
    return sorted(out, key=lambda x: x.t)


def _overlapping_gap(run: RunData, sep: AltitudeSeparation) -> dict[str, Any] | None:
    """Least |gap| while the formations' footprints overlap (None when they never do)."""
    stride = max(1, int(round(OVERLAP_DT / ALIGN_DT)))
    grid, gap = sep.t[::stride], sep.gap[::stride]
    margin = float(getattr(run.mission, "footprint_margin", DEFAULT_FOOTPRINT_MARGIN))
    fa, fb = sep.formations
    try:
        overlap = formations_overlap(
            [resample(grid, run.quads[a].odom.t, run.quads[a].odom.position) for a in run.agents_of(fa)],
            [resample(grid, run.quads[b].odom.t, run.quads[b].odom.position) for b in run.agents_of(fb)], margin)
    except ImportError:  # analysis without the ground-station package
        return None
    ok = overlap & np.isfinite(gap)
    if not np.any(ok):
        return None
    k = int(np.argmin(np.where(ok, np.abs(gap), np.inf)))
    return {"min_abs_m": float(abs(gap[k])), "t": float(grid[k]), "mission_time": float(run.mission_time(fa, grid[k])),
            "seconds": float(np.count_nonzero(ok) * stride * ALIGN_DT), "footprint_margin_m": margin}


def run_metrics(run: RunData) -> dict[str, Any]:
    """Every metric of the run as a JSON-ready dict (NaN -> null).

    Schema (times ``t`` in bag time [s since bag start], ``mission_time`` in the
    formation's mission time [s]):

    * ``schema``: 1; ``bag``; ``mission`` (name or null); ``mission_note``;
      ``duration_s``; ``start_time_ns``.
    * ``topics``: topic -> {type, count, rate_hz, max_gap_s} (rate and gap of the topics read).
    * ``formations``: "F" -> {scheme, agents, mission_clock_offset_s, mission_clock_spread_s,
      legs_from, legs: [{index, phase, start, end, moves}], phases: [{phase, start, end}]}.
    * ``step_response``: [{agent, formation, scheme, leg, phase, axis, t_step, t_end,
      y_initial, y_final, rise_time_s, overshoot_pct, settling_time_s, final_error_m}].
    * ``formation_error``: {per_agent: [{agent, formation, scheme, phase, rms_m, max_m, samples}],
      per_formation: [{formation, scheme, phase, rms_m, max_m, samples}]}.
    * ``control_effort``: {per_agent: [{agent, formation, scheme, integral_u2, peak_u, duration_s,
      samples, per_phase: {phase: integral_u2}}], per_scheme: {scheme: {agents, integral_u2_total,
      integral_u2_mean, peak_u}}}.
    * ``min_distance``: {distance_m, agents, t, mission_time, per_pair: {"a-b": m}, in_flight:
      {min_altitude_m, distance_m, agents, t, mission_time}} (odometry time-aligned on ``ALIGN_DT``).
    * ``altitude_separation``: null or {formations, min_abs_m, t, mission_time, mean_abs_m,
      required_m (mission's min_altitude_separation or null), while_overlapping: null or
      {min_abs_m, t, mission_time, seconds, footprint_margin_m}} (VL altitudes; overlap of the
      footprints of the measured positions).
    * ``failover``: {any, source_switches: [{agent, t, mission_time, from_source, to_source,
      from_station, to_station, kind, delay_s, uplink_silence_s}], station_changes: [{formation,
      t, mission_time, kind, formations, before, after, note, peer_silence_s}]}.
    """
    out: dict[str, Any] = {
        "schema": 1,
        "bag": str(run.path),
        "mission": getattr(run.mission, "name", None),
        "mission_note": run.mission_note,
        "duration_s": run.duration,
        "start_time_ns": run.start_ns,
    }
    out["topics"] = {
        topic: {"type": kind, "count": count,
                "rate_hz": run.topic_stats.get(topic, (0, math.nan, math.nan))[1],
                "max_gap_s": run.topic_stats.get(topic, (0, math.nan, math.nan))[2]}
        for topic, (kind, count) in sorted(run.topic_counts.items())}

    formations: dict[str, Any] = {}
    steps: list[dict[str, Any]] = []
    per_agent_err: list[dict[str, Any]] = []
    per_formation_err: list[dict[str, Any]] = []
    per_agent_u: list[dict[str, Any]] = []
    for formation in run.formations:
        legs, legs_from = formation_legs(run, formation)
        segments = formation_phases(run, formation)
        clock = run.clocks.get(formation, MissionClock(0.0))
        scheme = run.scheme_of(formation)
        formations[str(formation)] = {
            "scheme": scheme, "agents": run.agents_of(formation),
            "mission_clock_offset_s": clock.offset, "mission_clock_spread_s": clock.spread,
            "legs_from": legs_from, "legs": [asdict(leg) for leg in legs],
            "phases": [asdict(s) for s in segments]}
        f_phase: list[str] = []
        f_err: list[FloatArray] = []
        for agent in run.agents_of(formation):
            q = run.quads[agent]
            s = q.status
            commanded = ~np.isin(s.mode, UNCOMMANDED_MODES)  # a waiting agent reports no slot
            if len(q.odom.t) and np.any(commanded):
                for step in leg_steps(legs, run.mission_time(formation, q.odom.t), q.odom.position,
                                      run.mission_time(formation, s.t[commanded]), s.commanded[commanded],
                                      agent=agent, formation=formation, scheme=q.scheme):
                    m = step.metrics
                    steps.append({
                        "agent": agent, "formation": formation, "scheme": q.scheme, "leg": step.leg,
                        "phase": step.phase, "axis": step.axis, "t_step": step.t_step, "t_end": step.t_end,
                        "y_initial": step.y_initial, "y_final": step.y_final, "rise_time_s": m.rise_time,
                        "overshoot_pct": m.overshoot, "settling_time_s": m.settling_time,
                        "final_error_m": m.final_error})
            keep = ~np.isin(s.mode, UNCOMMANDED_MODES) & (s.phase != "")
            f_phase += list(s.phase[keep])
            f_err.append(s.formation_error[keep])
            for phase, st in error_stats_by_phase(list(s.phase), s.formation_error, list(s.mode)).items():
                per_agent_err.append({"agent": agent, "formation": formation, "scheme": q.scheme, "phase": phase,
                                      "rms_m": st.rms, "max_m": st.max, "samples": st.samples})
            c = q.control
            per_phase: dict[str, float] = {}
            for seg in segments:
                a, b = seg.start + clock.offset, seg.end + clock.offset
                per_phase[seg.phase] = per_phase.get(seg.phase, 0.0) + control_energy(c.t, c.u, a, b)
            per_agent_u.append({
                "agent": agent, "formation": formation, "scheme": q.scheme,
                "integral_u2": control_energy(c.t, c.u), "peak_u": peak_norm(c.u),
                "duration_s": float(c.t[-1] - c.t[0]) if len(c.t) > 1 else 0.0, "samples": len(c.t),
                "per_phase": per_phase})
        if f_err:
            for phase, st in error_stats_by_phase(f_phase, np.concatenate(f_err)).items():
                per_formation_err.append({"formation": formation, "scheme": scheme, "phase": phase,
                                          "rms_m": st.rms, "max_m": st.max, "samples": st.samples})
    out["formations"] = formations
    out["step_response"] = steps
    out["formation_error"] = {"per_agent": per_agent_err, "per_formation": per_formation_err}

    per_scheme: dict[str, Any] = {}
    for row in per_agent_u:
        entry = per_scheme.setdefault(row["scheme"] or "unknown",
                                      {"agents": [], "integral_u2_total": 0.0, "peak_u": math.nan})
        entry["agents"].append(row["agent"])
        entry["integral_u2_total"] += row["integral_u2"]
        if math.isfinite(row["peak_u"]):
            entry["peak_u"] = row["peak_u"] if math.isnan(entry["peak_u"]) else max(entry["peak_u"], row["peak_u"])
    for entry in per_scheme.values():
        entry["integral_u2_mean"] = entry["integral_u2_total"] / len(entry["agents"])
    out["control_effort"] = {"per_agent": per_agent_u, "per_scheme": per_scheme}

    tracks = {a: (q.odom.t, q.odom.position) for a, q in run.quads.items()}
    md = min_pairwise_distance(tracks)
    flying = min_pairwise_distance(tracks, min_altitude=IN_FLIGHT_ALTITUDE)
    out["min_distance"] = {
        "distance_m": md.distance, "agents": list(md.agents) if md.agents else None, "t": md.t,
        "mission_time": float(run.mission_time(run.quads[md.agents[0]].formation, md.t)) if md.agents else None,
        "per_pair": {f"{a}-{b}": d for (a, b), d in sorted(md.per_pair.items())},
        "in_flight": {"min_altitude_m": IN_FLIGHT_ALTITUDE, "distance_m": flying.distance,
                      "agents": list(flying.agents) if flying.agents else None, "t": flying.t,
                      "mission_time": float(run.mission_time(run.quads[flying.agents[0]].formation, flying.t))
                      if flying.agents else None}}

    out["altitude_separation"] = None
    with_leader = [f for f in run.formations if f in run.leaders and len(run.leaders[f].t)]
    if len(with_leader) >= 2:
        fa, fb = with_leader[0], with_leader[1]
        la, lb = run.leaders[fa], run.leaders[fb]
        sep = altitude_separation((fa, fb), la.t, la.position[:, 2], lb.t, lb.position[:, 2])
        out["altitude_separation"] = {
            "formations": [fa, fb], "min_abs_m": sep.min_abs, "t": sep.t_min,
            "mission_time": float(run.mission_time(fa, sep.t_min)), "mean_abs_m": sep.mean_abs,
            "required_m": getattr(run.mission, "min_altitude_separation", None),
            "while_overlapping": _overlapping_gap(run, sep)}

    switches = all_switches(run)
    changes = all_covering_changes(run)
    out["failover"] = {
        "any": is_failover(changes, switches),
        "source_switches": [{
            "agent": s.agent, "t": s.t, "mission_time": float(run.mission_time(run.quads[s.agent].formation, s.t)),
            "from_source": s.from_source, "to_source": s.to_source, "from_station": s.from_station,
            "to_station": s.to_station, "kind": s.kind, "delay_s": s.delay, "uplink_silence_s": s.uplink_silence}
            for s in switches],
        "station_changes": [{
            "formation": c.formation, "t": c.t, "mission_time": float(run.mission_time(c.formation, c.t)),
            "kind": c.kind, "formations": list(c.formations), "before": list(c.before), "after": list(c.after),
            "note": c.note, "peer_silence_s": c.peer_silence} for c in changes],
    }
    result: dict[str, Any] = _clean(out)
    return result
