"""The run summary, computed from the recorded bag (an independent reader)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from qf_bag.reader import read_messages, topics

# phases during which the formation is expected to hold its geometry
FORMATION_PHASES = ("track", "sweep", "hover", "done")


@dataclass
class QuadSummary:
    agent: int
    formation: int
    scheme: str
    final_formation_error: float  # [m] at the last status
    max_formation_error_after_join: float  # [m] over the tracking phases
    final_mode: str
    final_source: str
    sources_used: list[str] = field(default_factory=list)


@dataclass
class RunSummary:
    quads: list[QuadSummary]
    min_distance: float  # [m] between any two quadcopters
    min_distance_pair: tuple[int, int] | None
    stations: dict[int, list[str]]  # notes of each station's changes

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def summarize(bag: Path) -> RunSummary:
    last: dict[int, object] = {}
    max_error: dict[int, float] = {}
    sources: dict[int, list[str]] = {}
    positions: dict[int, np.ndarray] = {}
    min_distance, pair = math.inf, None
    notes: dict[int, list[str]] = {}
    # only the statuses: the odometry and control streams are most of a bag
    status_types = ("qf_interfaces/msg/AgentStatus", "qf_interfaces/msg/GroundStationStatus")
    wanted = [topic for topic, (msgtype, _) in topics(bag).items() if msgtype in status_types]
    for item in read_messages(bag, wanted):
        msg = item.message
        if item.msgtype == "qf_interfaces/msg/AgentStatus":
            agent = int(msg.agent)
            last[agent] = msg
            if msg.command_source not in sources.setdefault(agent, []):
                sources[agent].append(msg.command_source)
            if msg.phase in FORMATION_PHASES and msg.mode == "tracking":
                e = msg.formation_error
                max_error[agent] = max(max_error.get(agent, 0.0), math.sqrt(e.x**2 + e.y**2 + e.z**2))
            p = np.array([msg.position.x, msg.position.y, msg.position.z])
            if np.all(np.isfinite(p)):
                positions[agent] = p
                for other, q in positions.items():
                    if other != agent:
                        d = float(np.linalg.norm(p - q))
                        if d < min_distance:
                            min_distance, pair = d, (min(agent, other), max(agent, other))
        elif item.msgtype == "qf_interfaces/msg/GroundStationStatus":
            station_notes = notes.setdefault(int(msg.formation), [])
            if msg.note and (not station_notes or station_notes[-1] != msg.note):
                station_notes.append(msg.note)
    quads = []
    for agent in sorted(last):
        msg = last[agent]
        e = msg.formation_error  # type: ignore[attr-defined]
        quads.append(QuadSummary(
            agent=agent, formation=int(msg.formation), scheme=msg.scheme,  # type: ignore[attr-defined]
            final_formation_error=math.sqrt(e.x**2 + e.y**2 + e.z**2),
            max_formation_error_after_join=max_error.get(agent, math.nan),
            final_mode=msg.mode, final_source=msg.command_source,  # type: ignore[attr-defined]
            sources_used=sources.get(agent, []),
        ))
    return RunSummary(quads, min_distance if pair else math.nan, pair, notes)


def render(summary: RunSummary) -> str:
    lines = ["quad  formation  scheme           final error [m]  max error after join [m]  mode      sources"]
    for q in summary.quads:
        lines.append(
            f"quad{q.agent:<2d} {q.formation:^9d}  {q.scheme:<16s} {q.final_formation_error:15.3f}  "
            f"{q.max_formation_error_after_join:24.3f}  {q.final_mode:<9s} {', '.join(q.sources_used)}")
    if summary.min_distance_pair:
        a, b = summary.min_distance_pair
        lines.append(f"minimum distance between quadcopters: {summary.min_distance:.2f} m (quad{a}, quad{b})")
    return "\n".join(lines)
