"""A seeded random schedule of faults for chaos runs (pure: no rclpy, no clock).

:func:`chaos_schedule` draws, from one seed, a list of faults in the mission-file
syntax (``faults:``, docs/mission-format.md) plus forged commands that a test node
publishes itself (a forgery is not a fault of the run's own processes). The same
seed and mission always give the same schedule.

What is drawn, every ``gap`` seconds on average (exponential gaps) between
``start`` and ``duration - quiet_tail`` [s; mission time]:

* ``cut_uplink`` of a random quadcopter, and ``cut_relay`` of a random relay link,
  each for an outage in ``outage`` [s];
* ``kill`` of a random agent, of a ground station, or of the recorder, each with a
  ``restart_after`` in ``outage``;
* a forged (unsigned, far-away) command on a random quadcopter's uplink.

Plants are not killed: a plant is the aircraft itself, and a restarted plant would
be a new vehicle at its initial position. So that every formation can finish in
its slots, faults never pile up on one formation: a fault occupies the formation it
hits until its outage is over (a station kill, or the recorder's, occupies every
formation: the peer station covers, and a second fault there could leave a
quadcopter with no command source at all, which lands it for good). Outages end
``quiet_tail`` before the end of the mission, so the formations settle.
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from typing import Any

from qf_mission import Mission

KINDS: tuple[str, ...] = ("cut_uplink", "cut_relay", "kill_agent", "kill_station",
                          "kill_recorder", "forge")
"""What a drawn event can be, in the order the generator picks from."""


@dataclass(frozen=True)
class ChaosSettings:
    """How dense and how long the faults are [s; mission time].

    :param start: no fault before this (the join).
    :param quiet_tail: every outage is over this long before the end.
    :param gap: mean time between two drawn events.
    :param outage: shortest and longest outage (cut duration, ``restart_after``).
    :param kinds: the event kinds to draw from (a subset of :data:`KINDS`).
    """

    start: float = 16.0
    quiet_tail: float = 8.0
    gap: float = 2.5
    outage: tuple[float, float] = (1.5, 4.0)
    kinds: tuple[str, ...] = KINDS

    def __post_init__(self) -> None:
        low, high = self.outage
        if not (self.start >= 0 and self.quiet_tail >= 0 and self.gap > 0 and 0 < low <= high):
            raise ValueError(f"chaos settings: expected start, quiet_tail >= 0, gap > 0 and "
                             f"0 < outage[0] <= outage[1], found {self}")
        unknown = sorted(set(self.kinds) - set(KINDS))
        if unknown or not self.kinds:
            raise ValueError(f"chaos settings: kinds {unknown or 'none'} are not among {KINDS}")


@dataclass(frozen=True)
class Forgery:
    """An unsigned command a test node publishes on ``agent``'s uplink at ``at`` [s]."""

    at: float
    agent: int


@dataclass(frozen=True)
class ChaosSchedule:
    """The drawn schedule: mission-file faults (sorted by ``at``) and forgeries."""

    seed: int
    faults: tuple[dict[str, Any], ...]
    forgeries: tuple[Forgery, ...]

    def describe(self) -> str:
        """One line per event, in time order, for logs and reports."""
        lines = [f"t={f['at']:6.2f} s {f['kind']} "
                 + " ".join(f"{k}={v}" for k, v in f.items() if k not in ("at", "kind"))
                 for f in self.faults]
        lines += [f"t={g.at:6.2f} s forge agent={g.agent}" for g in self.forgeries]
        return "\n".join(sorted(lines))


def chaos_schedule(mission: Mission, seed: int,
                   settings: ChaosSettings | None = None) -> ChaosSchedule:
    """Draw the faults of a chaos run of ``mission`` from ``seed``.

    :param mission: the mission to fly (its formations, agents, relay graphs, duration).
    :param seed: the seed: one seed, one schedule.
    :param settings: density and outages; the defaults when None.
    :return: faults for the mission file's ``faults:`` and the forgeries.
    :raises ValueError: when the mission is too short for ``start`` plus ``quiet_tail``.
    """
    s = settings or ChaosSettings()
    end = mission.duration - s.quiet_tail  # every outage is over by then
    if end <= s.start + s.outage[1]:
        raise ValueError(f"chaos: mission of {mission.duration:g} s is too short for start "
                         f"{s.start:g} s, an outage of {s.outage[1]:g} s and a quiet tail of "
                         f"{s.quiet_tail:g} s")
    rng = random.Random(seed)
    formations = {f.id: f for f in mission.formations}
    free_at = dict.fromkeys(formations, 0.0)  # formation -> when its last outage ends
    faults: list[dict[str, Any]] = []
    forgeries: list[Forgery] = []
    t = s.start
    while True:
        t = round(t + rng.expovariate(1.0 / s.gap), 2)
        outage = round(rng.uniform(*s.outage), 2)
        if t + outage > end:
            break
        kind = rng.choice(s.kinds)
        formation = rng.choice(sorted(formations))
        plan = formations[formation]
        agent = rng.choice(sorted(plan.agent_ids))
        if kind == "forge":  # refused by the signature check: occupies nothing
            forgeries.append(Forgery(t, agent))
            continue
        whole_run = kind in ("kill_station", "kill_recorder")
        hit = sorted(formations) if whole_run else [formation]
        if any(free_at[f] > t for f in hit):
            continue  # that formation is still recovering: draw the next event
        fault = _fault(kind, t, outage, formation, agent, tuple(plan.relay_sources(agent)),
                       rng)
        if fault is None:
            continue
        faults.append(fault)
        for f in hit:
            free_at[f] = t + outage
    return ChaosSchedule(seed, tuple(faults), tuple(forgeries))


def _fault(kind: str, at: float, outage: float, formation: int, agent: int,
           relay_sources: tuple[int, ...], rng: random.Random) -> dict[str, Any] | None:
    """One mission-file fault of ``kind``; None when it cannot apply (no relay link)."""
    if kind == "cut_uplink":
        return {"at": at, "kind": "cut_uplink", "agent": agent, "duration": outage}
    if kind == "cut_relay":
        if not relay_sources:
            return None
        return {"at": at, "kind": "cut_relay", "from": rng.choice(relay_sources), "to": agent,
                "duration": outage}
    target = kind.removeprefix("kill_")
    fault: dict[str, Any] = {"at": at, "kind": "kill", "target": target}
    if target == "agent":
        fault["agent"] = agent
    elif target == "station":
        fault["formation"] = formation
    fault["restart_after"] = outage
    return fault


def chaos_mission(data: dict[str, Any], schedule: ChaosSchedule) -> dict[str, Any]:
    """The decoded mission file ``data`` with the schedule's faults, named for its seed.

    :param data: a mission file as YAML decodes it (its own ``faults`` are replaced).
    :return: a new mapping; ``data`` is left as it was.
    """
    header = dict(data["mission"], name=f"{data['mission']['name']}_chaos{schedule.seed}")
    return {**data, "mission": header, "faults": [dict(f) for f in schedule.faults]}
