"""A recorded qf run as numpy arrays: :class:`RunData` and its series.

Times
-----
Every time in :class:`RunData` is in seconds since the first message read from
the bag (``RunData.start_ns``, recorder clock). Odometry and agent status use
their header stamps (when the state was valid; the plant and agents stamp with
the same clock the recorder uses), everything else its receive time in the bag.
Mission time [s] of formation F is ``t - RunData.clocks[F].offset``; the offset
comes from the uplink commands (stamp and ``mission_time`` are both set by the
issuing station, so the offset is exact up to the station's own jitter).

Units and frames: positions in metres in the ``world`` frame (ENU, z up); the
control vector U = (u - m g [N], tau_yaw, tau_pitch, tau_roll [rad/s^2]) is of
mixed units, so ``||U||`` and ``int ||U||^2 dt`` are too (as in the paper's Fig. 8).

This module only holds the data; :mod:`qf_analysis.loading` fills it from a bag.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from qf_bag.columns import SkippedMessages

FloatArray = npt.NDArray[np.float64]
StrArray = npt.NDArray[np.object_]

AXES = ("x", "y", "z")
"""World axes, in the column order of every (N, 3) array."""


def empty(*shape: int) -> FloatArray:
    """A float array with no rows: shape (0,) or (0, *shape)."""
    return np.zeros((0, *shape), dtype=float) if shape else np.zeros(0, dtype=float)


def strings(values: Sequence[str] = ()) -> StrArray:
    """``values`` as a 1-D object array of ``str``."""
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

    t: FloatArray = field(default_factory=empty)
    receive_t: FloatArray = field(default_factory=empty)
    position: FloatArray = field(default_factory=lambda: empty(3))


@dataclass
class ControlSeries:
    """Control vectors sent by one agent, in receive order.

    :ivar t: receive time [s since bag start], shape (M,).
    :ivar u: U = (thrust u - m g [N], tau_yaw, tau_pitch, tau_roll [rad/s^2]), shape (M, 4).
    :ivar stamp: header stamp, when the agent computed it [s since bag start], shape (M,).
    """

    t: FloatArray = field(default_factory=empty)
    u: FloatArray = field(default_factory=lambda: empty(4))
    stamp: FloatArray = field(default_factory=empty)

    @property
    def norm(self) -> FloatArray:
        """``||U||_2`` per sample (mixed units), shape (M,)."""
        return np.linalg.norm(self.u, axis=1) if len(self.u) else empty()


@dataclass
class StatusSeries:
    """``AgentStatus`` of one agent, sorted by ``t``; string fields are object arrays.

    :ivar t: header stamp [s since bag start], shape (K,).
    :ivar mode: ``waiting|tracking|holding|landing|landed|overrun``
        (:class:`qf_core.vocabulary.AgentMode`).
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
    :ivar receive_t: receive time in the bag [s since bag start], (K,).
    :ivar scheme: control scheme the agent reports, object array.
    :ivar control_rate: the control rate the agent achieved over its rate window [Hz]
        (NaN: not measured yet, or a bag recorded before the field), (K,).
    :ivar min_stable_rate: the lowest control rate its design is stable at [Hz], (K,).
    """

    t: FloatArray = field(default_factory=empty)
    mode: StrArray = field(default_factory=strings)
    source: StrArray = field(default_factory=strings)
    station: StrArray = field(default_factory=strings)
    phase: StrArray = field(default_factory=strings)
    command_age: FloatArray = field(default_factory=empty)
    commanded: FloatArray = field(default_factory=lambda: empty(3))
    reference: FloatArray = field(default_factory=lambda: empty(3))
    position: FloatArray = field(default_factory=lambda: empty(3))
    tracking_error: FloatArray = field(default_factory=lambda: empty(3))
    formation_error: FloatArray = field(default_factory=lambda: empty(3))
    control_effort: FloatArray = field(default_factory=empty)
    nearest_distance: FloatArray = field(default_factory=empty)
    receive_t: FloatArray = field(default_factory=empty)
    scheme: StrArray = field(default_factory=strings)
    control_rate: FloatArray = field(default_factory=empty)
    min_stable_rate: FloatArray = field(default_factory=empty)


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

    t: FloatArray = field(default_factory=empty)
    stamp: FloatArray = field(default_factory=empty)
    mission_time: FloatArray = field(default_factory=empty)
    seq: npt.NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    phase: StrArray = field(default_factory=strings)
    station: StrArray = field(default_factory=strings)
    position: FloatArray = field(default_factory=lambda: empty(3))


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
    :ivar covering_mission_time: mission time of each covered formation [s], one tuple per
        heartbeat.
    :ivar phase: phase of its own formation, object array.
    :ivar mission_time: its own formation's mission time [s], (H,).
    :ivar commanded_altitude: VL altitude it commands for its own formation [m], (H,).
    :ivar altitude_hold: true while it holds altitude for the height separation, (H,) bool.
    :ivar note: one line on what it does, object array.
    """

    formation: int
    name: str = ""
    t: FloatArray = field(default_factory=empty)
    covering: list[tuple[int, ...]] = field(default_factory=list)
    covering_mission_time: list[tuple[float, ...]] = field(default_factory=list)
    phase: StrArray = field(default_factory=strings)
    mission_time: FloatArray = field(default_factory=empty)
    commanded_altitude: FloatArray = field(default_factory=empty)
    altitude_hold: npt.NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    note: StrArray = field(default_factory=strings)


@dataclass
class LeaderSeries:
    """``/formation{F}/virtual_leader`` poses.

    :ivar t: receive time [s since bag start], (V,).
    :ivar position: VL position [m; world], (V, 3).
    """

    t: FloatArray = field(default_factory=empty)
    position: FloatArray = field(default_factory=lambda: empty(3))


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
    return MissionClock(offset, float(np.max(np.abs(residual - offset))),
                        int(np.count_nonzero(ok)))


@dataclass
class RunData:
    """A recorded run as arrays (see the module docstring for the time base).

    :ivar path: the bag folder.
    :ivar start_ns: receive time of the first message read [ns since epoch]; t = 0.
    :ivar duration: from the first to the last message read [s].
    :ivar topic_counts: topic -> (type, message count) of every topic in the bag.
    :ivar topic_stats: topic -> (count, mean rate [Hz], largest gap [s]) of the topics read.
    :ivar quads: agent -> its data.
    :ivar stations: formation -> heartbeats of the formation's own station.
    :ivar leaders: formation -> virtual-leader poses.
    :ivar clocks: formation -> mission clock.
    :ivar mission: the mission copied into the bag folder, or ``None``.
    :ivar mission_note: why there is no mission ('' when there is one).
    :ivar skipped: messages of the topics read that could not be decoded, left out of
        every series.
    :ivar file_notes: what the one-pass reader refused in the bag's files (damage);
        rosbags read those files instead (:attr:`qf_bag.columns.BagColumns.file_notes`).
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
    skipped: SkippedMessages = field(default_factory=SkippedMessages)
    file_notes: tuple[str, ...] = ()

    @property
    def formations(self) -> list[int]:
        """Formation numbers present in the run, sorted."""
        return sorted({q.formation for q in self.quads.values()} | set(self.stations)
                      | set(self.leaders))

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
