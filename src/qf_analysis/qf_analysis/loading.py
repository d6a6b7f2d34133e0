"""Read a recorded qf run into :class:`~qf_analysis.data.RunData`.

The one module of the analysis that knows topic names and message fields. A bag
is read once, column by column (:func:`qf_bag.columns.read_columns`): only the
topics of the streams asked for, and of those only the fields used. The streams:

===========  =========================================  ===========================================
stream       topic                                      type
===========  =========================================  ===========================================
``odom``     ``/formation{F}/quad{i}/odom``             ``nav_msgs/msg/Odometry``
``control``  ``/formation{F}/quad{i}/control``          ``qf_interfaces/msg/ControlInput``
``status``   ``/formation{F}/quad{i}/status``           ``qf_interfaces/msg/AgentStatus``
``uplink``   ``/formation{F}/quad{i}/uplink``           ``qf_interfaces/msg/VirtualLeaderCommand``
``station``  ``/formation{F}/ground_station/status``    ``qf_interfaces/msg/GroundStationStatus``
``leader``   ``/formation{F}/virtual_leader``           ``geometry_msgs/msg/PoseStamped``
===========  =========================================  ===========================================

Relays and markers are never read (not needed, and a fifth of the messages). The
mission is read from ``mission.yaml`` in the bag folder when present
(``tools/run_mission.py`` copies it there). A message that cannot be decoded
(any process may publish any bytes on a topic) is left out of its series and
counted in :attr:`RunData.skipped <qf_analysis.data.RunData>`; the rest is read
as usual.
"""

from __future__ import annotations

import contextlib
import math
import re
from collections.abc import Collection, Sequence
from enum import StrEnum
from pathlib import Path
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from qf_bag.columns import TopicColumns, read_columns
from qf_bag.errors import BagError
from qf_core.vocabulary import StationPhase
from qf_mission import MissionError, load_mission

from .data import (
    ControlSeries,
    FloatArray,
    LeaderSeries,
    MissionClock,
    OdomSeries,
    QuadData,
    RunData,
    StationData,
    StatusSeries,
    UplinkSeries,
    empty,
    estimate_mission_clock,
)

MISSION_MANIFEST = "mission.yaml"
"""Copy of the mission file that ``tools/run_mission.py`` puts in the bag folder."""
STATION_IDLE_PHASES: Final = (StationPhase.WAITING, StationPhase.READY, StationPhase.STANDBY, "")
"""Station phases in which its ``mission_time`` does not run."""
NS = 1_000_000_000
"""Nanoseconds per second."""


class Stream(StrEnum):
    """A kind of recorded topic (see the module docstring)."""

    ODOM = "odom"
    CONTROL = "control"
    STATUS = "status"
    UPLINK = "uplink"
    STATION = "station"
    LEADER = "leader"


ALL_STREAMS: Final = frozenset(Stream)
"""Everything the metrics and figures use."""
STATUS_STREAMS: Final = frozenset({Stream.STATUS, Stream.STATION})
"""Status and heartbeats: a tenth of a bag's messages."""
SUMMARY_STREAMS: Final = frozenset({Stream.STATUS, Stream.STATION, Stream.CONTROL})
"""What the run summary uses: the status streams and the control stamps."""

_QUAD_TOPIC = re.compile(r"^/formation(\d+)/quad(\d+)/(odom|control|status|uplink)$")
_STATION_TOPIC = re.compile(r"^/formation(\d+)/ground_station/status$")
_LEADER_TOPIC = re.compile(r"^/formation(\d+)/virtual_leader$")


def _xyz(field: str) -> tuple[str, str, str]:
    return (f"{field}.x", f"{field}.y", f"{field}.z")


_STAMP = ("header.stamp.sec", "header.stamp.nanosec")
_FIELDS: Final[dict[Stream, tuple[str, ...]]] = {
    Stream.ODOM: (*_STAMP, *_xyz("pose.pose.position")),
    Stream.CONTROL: (*_STAMP, "thrust", "tau_yaw", "tau_pitch", "tau_roll"),
    Stream.STATUS: (*_STAMP, "scheme", "mode", "command_source", "station", "phase", "command_age",
                    *_xyz("commanded_position"), *_xyz("reference"), *_xyz("position"),
                    *_xyz("tracking_error"), *_xyz("formation_error"), "control_effort",
                    "nearest_neighbour_distance", "control_rate", "min_stable_rate"),
    Stream.UPLINK: (*_STAMP, "mission_time", "seq", "phase", "station", *_xyz("position")),
    Stream.STATION: ("station", "covering", "covering_mission_time", "phase", "mission_time",
                     "commanded_altitude", "altitude_hold", "note"),
    Stream.LEADER: _xyz("pose.position"),
}
"""The fields read from each stream's messages."""
_ADDED: Final = frozenset({"control_rate", "min_stable_rate"})
"""Fields bags recorded before they were added lack (``AgentStatus`` since issue 18): NaN."""


def stream_of(topic: str) -> tuple[Stream, int, int] | None:
    """(stream, formation, agent) of a qf topic (agent 0 for stations and leaders), else None."""
    quad = _QUAD_TOPIC.match(topic)
    if quad:
        return Stream(quad.group(3)), int(quad.group(1)), int(quad.group(2))
    station = _STATION_TOPIC.match(topic)
    if station:
        return Stream.STATION, int(station.group(1)), 0
    leader = _LEADER_TOPIC.match(topic)
    if leader:
        return Stream.LEADER, int(leader.group(1)), 0
    return None


def load_run(bag: Path, streams: Collection[Stream] = ALL_STREAMS) -> RunData:
    """Read the bag folder ``bag`` once into :class:`RunData`.

    :param bag: the bag folder.
    :param streams: the streams to read (:data:`ALL_STREAMS`, or :data:`STATUS_STREAMS`
        for the summary); the others stay empty. Times count from the first message read.
        Messages that cannot be decoded are skipped and counted (``RunData.skipped``).
    :raises BagError: when ``bag`` is not a readable rosbag2 bag.
    """
    bag = Path(bag)
    if not bag.is_dir():
        raise BagError(f"{bag}: no such bag folder")
    wanted = set(streams)

    def select(topic: str, _msgtype: str) -> Sequence[str]:
        kind = stream_of(topic)
        return _FIELDS[kind[0]] if kind is not None and kind[0] in wanted else ()

    read = read_columns(bag, select, _ADDED)
    columns = {t: c for t, c in read.columns.items() if len(c)}  # a topic may have none
    start_ns = min((int(c.timestamp_ns[0]) for c in columns.values()), default=0)
    end_ns = max((int(c.timestamp_ns[-1]) for c in columns.values()), default=start_ns)

    quads: dict[int, QuadData] = {}
    stations: dict[int, StationData] = {}
    leaders: dict[int, LeaderSeries] = {}
    for topic, cols in sorted(columns.items()):
        kind, formation, agent = stream_of(topic) or (None, 0, 0)
        if kind == Stream.STATION:
            stations[formation] = _station(formation, cols, start_ns)
        elif kind == Stream.LEADER:
            leaders[formation] = LeaderSeries(_seconds(cols.timestamp_ns, start_ns),
                                              _stack(cols, *_FIELDS[Stream.LEADER]))
        elif kind is not None:
            q = quads.setdefault(agent, QuadData(agent, formation))
            if kind == Stream.ODOM:
                q.odom = _odom(cols, start_ns)
            elif kind == Stream.CONTROL:
                q.control = ControlSeries(_seconds(cols.timestamp_ns, start_ns),
                                          _stack(cols, *_FIELDS[Stream.CONTROL][2:]),
                                          _seconds(_stamp_ns(cols), start_ns))
            elif kind == Stream.STATUS:
                q.status, q.scheme = _status(cols, start_ns)
            else:
                q.uplink = _uplink(cols, start_ns)

    mission, mission_note = _load_manifest(bag)
    if mission is not None:
        for q in quads.values():
            if not q.scheme:
                with contextlib.suppress(KeyError):
                    q.scheme = mission.formation_of(q.agent).scheme
    return RunData(
        path=bag, start_ns=start_ns, duration=(end_ns - start_ns) * 1e-9,
        topic_counts=read.topics,
        topic_stats={t: _rate_and_gap(_seconds(c.timestamp_ns, start_ns))
                     for t, c in columns.items()},
        quads=dict(sorted(quads.items())), stations=dict(sorted(stations.items())),
        leaders=dict(sorted(leaders.items())), clocks=_mission_clocks(quads, stations),
        mission=mission, mission_note=mission_note, skipped=read.skipped,
        file_notes=read.file_notes)


# --------------------------------------------------------------------------
# One stream each: the fields of its messages
# --------------------------------------------------------------------------

def _seconds(ns: npt.NDArray[np.int64], start_ns: int) -> FloatArray:
    """Times [ns since epoch] as seconds since ``start_ns``."""
    return ((np.asarray(ns, dtype=np.int64) - start_ns) * 1e-9).astype(np.float64, copy=False)


def _stamp_ns(cols: TopicColumns) -> npt.NDArray[np.int64]:
    """Header stamps [ns]; the receive time where a message has no stamp (0)."""
    f = cols.fields
    ns = f["header.stamp.sec"].astype(np.int64) * NS + f["header.stamp.nanosec"].astype(np.int64)
    return np.where(ns > 0, ns, cols.timestamp_ns)


def _stack(cols: TopicColumns, *names: str) -> FloatArray:
    """The fields ``names`` side by side as floats, (N, len(names))."""
    return np.column_stack([cols.fields[n].astype(float) for n in names]).reshape(
        len(cols), len(names))


def _odom(cols: TopicColumns, start_ns: int) -> OdomSeries:
    t = _seconds(_stamp_ns(cols), start_ns)
    order = np.argsort(t, kind="stable")
    position = _stack(cols, *_xyz("pose.pose.position"))
    return OdomSeries(t[order], _seconds(cols.timestamp_ns, start_ns)[order], position[order])


def _status(cols: TopicColumns, start_ns: int) -> tuple[StatusSeries, str]:
    """The status series (sorted by stamp) and the last scheme it reports ('' if none)."""
    f = cols.fields
    t = _seconds(_stamp_ns(cols), start_ns)
    o = np.argsort(t, kind="stable")
    reported = [s for s in f["scheme"] if s]
    series = StatusSeries(
        t[o], f["mode"][o], f["command_source"][o], f["station"][o], f["phase"][o],
        f["command_age"][o].astype(float), _stack(cols, *_xyz("commanded_position"))[o],
        _stack(cols, *_xyz("reference"))[o], _stack(cols, *_xyz("position"))[o],
        _stack(cols, *_xyz("tracking_error"))[o], _stack(cols, *_xyz("formation_error"))[o],
        f["control_effort"][o].astype(float), f["nearest_neighbour_distance"][o].astype(float),
        _seconds(cols.timestamp_ns, start_ns)[o], f["scheme"][o],
        _floats_or_nan(cols, "control_rate")[o], _floats_or_nan(cols, "min_stable_rate")[o])
    return series, str(reported[-1]) if reported else ""


def _floats_or_nan(cols: TopicColumns, name: str) -> FloatArray:
    """The field ``name`` as floats; NaN for a bag recorded before it existed (:data:`_ADDED`)."""
    column = cols.fields.get(name)
    return np.full(len(cols), math.nan) if column is None else column.astype(float)


def _uplink(cols: TopicColumns, start_ns: int) -> UplinkSeries:
    f = cols.fields
    return UplinkSeries(
        _seconds(cols.timestamp_ns, start_ns), _seconds(_stamp_ns(cols), start_ns),
        f["mission_time"].astype(float), f["seq"].astype(np.int64), f["phase"], f["station"],
        _stack(cols, *_xyz("position")))


def _station(formation: int, cols: TopicColumns, start_ns: int) -> StationData:
    f = cols.fields
    names = f["station"]
    return StationData(
        formation, str(names[-1]) if len(names) else "", _seconds(cols.timestamp_ns, start_ns),
        [tuple(int(c) for c in a) for a in f["covering"]],
        [tuple(float(c) for c in a) for a in f["covering_mission_time"]],
        f["phase"], f["mission_time"].astype(float), f["commanded_altitude"].astype(float),
        f["altitude_hold"].astype(bool), f["note"])


# --------------------------------------------------------------------------
# Run-level
# --------------------------------------------------------------------------

def _rate_and_gap(t: FloatArray) -> tuple[int, float, float]:
    """(count, mean rate [Hz], largest gap [s]) of receive times ``t`` [s]."""
    span = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    rate = (len(t) - 1) / span if span > 0 else math.nan
    gap = float(np.max(np.diff(t))) if len(t) > 1 else math.nan
    return len(t), rate, gap


def _mission_clocks(quads: dict[int, QuadData],
                    stations: dict[int, StationData]) -> dict[int, MissionClock]:
    """Mission clock per formation: from its uplinks, else its station's heartbeats.

    A formation with neither gets the clock of another (the stations start their
    mission clocks together, ``docs/mission-format.md``).
    """
    clocks: dict[int, MissionClock] = {}
    for formation in sorted({q.formation for q in quads.values()} | set(stations)):
        own = [q.uplink for q in quads.values() if q.formation == formation]
        clock = estimate_mission_clock(
            np.concatenate([u.stamp for u in own]) if own else empty(),
            np.concatenate([u.mission_time for u in own]) if own else empty())
        if clock.samples == 0 and formation in stations:
            s = stations[formation]
            running = ~np.isin(s.phase, STATION_IDLE_PHASES)
            clock = estimate_mission_clock(s.t[running], s.mission_time[running])
        clocks[formation] = clock
    known = [mc for mc in clocks.values() if mc.samples]
    if known:
        for formation in [f for f, mc in clocks.items() if mc.samples == 0]:
            clocks[formation] = MissionClock(known[0].offset, known[0].spread, 0)
    return clocks


def _load_manifest(bag: Path) -> tuple[Any, str]:
    """The mission in the bag folder and '' , or None and why there is none."""
    path = bag / MISSION_MANIFEST
    if not path.is_file():
        return None, (f"no {MISSION_MANIFEST} in the bag folder: legs taken from the "
                      "recorded phases")
    try:
        return load_mission(path), ""
    except MissionError as error:
        return None, f"{MISSION_MANIFEST} refused ({error}): legs taken from the recorded phases"
