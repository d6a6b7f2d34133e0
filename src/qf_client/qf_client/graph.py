"""The run's formations as the graph shows them (pure, no rclpy).

Every ground station publishes its heartbeat on
``/formation{F}/ground_station/status`` (:func:`qf_core.names.station_status_topic`),
and a station that covers its peer's formation lists it in the heartbeat's
``covering``. A formation is there when a station's heartbeat topic has a publisher
or a heartbeat covers it; it can take goals once a station covering it is past
``waiting`` (heard its agents and its peer).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from qf_core.names import station_status_topic
from qf_core.vocabulary import StationPhase

_STATUS = re.compile(r"^/formation(\d+)/ground_station/status$")


def status_formation(topic: str) -> int | None:
    """The formation whose station publishes heartbeats on ``topic``; None for any other."""
    match = _STATUS.match(topic)
    if match is None:
        return None
    formation = int(match.group(1))
    return formation if station_status_topic(formation) == topic else None


@dataclass(frozen=True)
class Heartbeat:
    """What the client keeps of a station's heartbeat.

    :ivar formation: the station's own formation.
    :ivar phase: its phase (``waiting``, ``ready``, ``standby`` or a mission phase).
    :ivar covering: the formations it commands now.
    """

    formation: int
    phase: str
    covering: tuple[int, ...]


def formations_seen(published: Iterable[int], heartbeats: Mapping[int, Heartbeat]
                    ) -> set[int]:
    """The formations of the run: stations publishing heartbeats, and what they cover."""
    seen = set(published)
    for beat in heartbeats.values():
        seen.update(beat.covering)
    return seen


def ready(formation: int, heartbeats: Mapping[int, Heartbeat]) -> bool:
    """True once a station covers ``formation`` and, if it is the formation's own, is past
    ``waiting``."""
    return any(formation in beat.covering
               and (beat.formation != formation or beat.phase != StationPhase.WAITING)
               for beat in heartbeats.values())


def missing_line(wanted: Iterable[int], seen: Iterable[int]) -> str:
    """``formation 3 (found: 1, 2)``: what was looked for and not found, and what was."""
    found = sorted(set(seen))
    lost = sorted(set(wanted) - set(found))
    names = ", ".join(str(f) for f in lost)
    return (f"formation{'s' if len(lost) > 1 else ''} {names} "
            f"(found: {', '.join(str(f) for f in found) or 'none'})")
