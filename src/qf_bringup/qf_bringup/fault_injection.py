"""The run's faults, applied when due: the mission's, the live ones, and the run's own kinds.

The mission's faults (:class:`~qf_mission.model.Fault`) are scheduled as events
(:mod:`qf_mission.fault_events`) and applied by mission time:

* ``cut_uplink``, ``cut_relay``: the link is cut through a parameter of the nodes,
  ``cut_uplinks`` of every running station (either may cover a formation) and
  ``cut_relays_from`` of the receiving agent; a timed cut is restored at its end;
* ``stop_station``, ``kill``: the process that hosts the node is killed (kill -9),
  with every node it hosts; ``restart_station`` and a kill's ``restart_after`` start
  it again (:class:`~.supervisor.Supervisor`). A restarted station is handed the
  uplink cuts in force, again every :data:`REAPPLY_PERIOD` while it refuses them, at
  most :data:`REAPPLY_TRIES` times.

Live faults come from ``tools/qf_fault.py kill`` over the monitor's fault channel,
are applied at once and answered. A fault of another kind (a multi-host run's pulled
link) is scheduled with these and handed to the run (:meth:`~.run.Run.apply_other`).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace
from typing import Protocol

from qf_core.node_kinds import NodeKind
from qf_core.vocabulary import KillTarget
from qf_mission import Fault, FaultKind, parse_live_fault
from qf_mission.fault_events import FaultEdge, FaultEvent, FaultSchedule, fault_events

from . import processes as proc
from .monitor import MissionMonitor
from .supervisor import RunProcesses, Supervisor, hosted

REAPPLY_PERIOD = 2.0  # [s] between attempts to hand a restarted station the cuts in force
REAPPLY_TRIES = 10


class OtherFault(Protocol):
    """A fault the mission does not know, scheduled with the mission's and applied by
    :meth:`~.run.Run.apply_other` of a subclass (a multi-host run's pulled link)."""

    @property
    def at(self) -> float:
        """When it begins [s; mission time]."""


class FaultInjection:
    """Applies the run's faults when they are due.

    :param run: the run whose processes and nodes the faults act on.
    :param supervisor: kills and restarts go through it (its crash book knows who was
        killed on purpose).
    :param other: applies an event of a fault that is not the mission's.
    """

    def __init__(self, run: RunProcesses, supervisor: Supervisor,
                 other: Callable[[FaultEvent[OtherFault], float], None]) -> None:
        self.run, self.supervisor, self.other = run, supervisor, other
        self.pending: FaultSchedule[Fault | OtherFault] = FaultSchedule(
            fault_events(sorted(run.mission.faults, key=lambda f: f.at)))
        self.cut_uplinks: set[int] = set()
        self.cut_relays: dict[int, set[int]] = {}
        self.live_results: dict[str, tuple[bool, str]] = {}  # live request id -> answer

    def apply_due(self, monitor: MissionMonitor, now: float) -> None:
        """Apply every event due at ``now`` [s; mission time], earliest first."""
        while (event := self.pending.pop_due(now)) is not None:
            self.apply(monitor, event, now)

    def apply(self, monitor: MissionMonitor, event: FaultEvent[Fault | OtherFault],
              now: float) -> None:
        """Apply one event at ``now`` [s; mission time] and say what it did."""
        fault, edge = event.fault, event.edge
        if not isinstance(fault, Fault):
            self.other(event, now)
            return
        kind = fault.kind
        say = f"[fault t={now:6.1f} s] {kind} {event.label}"
        if edge == FaultEdge.REAPPLY:
            if not self.push_uplink_cuts(monitor, say) and event.attempt < REAPPLY_TRIES:
                self.pending.push(FaultEvent(now + REAPPLY_PERIOD, FaultEdge.REAPPLY, fault,
                                             event.attempt + 1))
            return
        if kind == FaultKind.CUT_UPLINK:
            agent = _number(fault.agent)
            (self.cut_uplinks.add if edge == FaultEdge.BEGIN else self.cut_uplinks.discard)(agent)
            print(f"{say}: uplink ground station -> quad{agent}", flush=True)
            self.push_uplink_cuts(monitor, say)
        elif kind == FaultKind.CUT_RELAY:
            src, dst = _number(fault.from_agent), _number(fault.to_agent)
            cut = self.cut_relays.setdefault(dst, set())
            (cut.add if edge == FaultEdge.BEGIN else cut.discard)(src)
            receiver = self.run.node(NodeKind.AGENT, self.run.mission.formation_of(dst).id, dst)
            error = monitor.set_parameter(receiver.name, "cut_relays_from", sorted(cut) or [0])
            print(f"{say}: relay quad{src} -> quad{dst}" + (f" ({error})" if error else ""),
                  flush=True)
        elif kind in (FaultKind.STOP_STATION, FaultKind.KILL) and edge == FaultEdge.BEGIN:
            target = self.fault_process(fault)
            if not target.running:
                print(f"{say}: {target.name} is not running; nothing to kill", flush=True)
                return
            proc.kill(target)
            self.supervisor.crashes.on_kill(target.label)
            print(f"{say}: killed {target.name} (kill -9){hosted(target)}", flush=True)
        elif kind in (FaultKind.RESTART_STATION, FaultKind.KILL):
            target = self.fault_process(fault)
            if target.running:
                print(f"{say}: {target.name} is running already", flush=True)
                return
            self.supervisor.restart(target, monitor)
            print(f"{say}: restarted {target.name}{hosted(target)}", flush=True)
            if self.cut_uplinks and any(n.kind == NodeKind.GROUND_STATION for n in target.nodes):
                # a restarted station must honour the cuts still in force
                self.pending.push(FaultEvent(now + REAPPLY_PERIOD, FaultEdge.REAPPLY, fault))

    def take_live(self, monitor: MissionMonitor, now: float | None) -> None:
        """Apply the faults ``tools/qf_fault.py kill`` asked for, and answer each request.

        :param now: mission time [s]; None before the mission clock started.
        """
        while monitor.fault_requests:
            text = monitor.fault_requests.pop(0)
            try:
                request = json.loads(text)
                request_id, raw = str(request["id"]), request["fault"]
            except (ValueError, KeyError, TypeError) as error:
                print(f"[fault] refused a live request {text[:80]!r}: {error}", flush=True)
                continue
            if not monitor.first_time(request_id):
                ok, line = self.live_results.get(request_id, (False, "still being applied"))
                monitor.answer_fault(request_id, ok, line)
                continue
            try:
                fault = parse_live_fault(raw, self.run.mission)
                if now is None:
                    raise ValueError("the mission has not started yet")
            except ValueError as error:
                ok, line = False, str(error)
            else:
                fault = replace(fault, at=now)
                self.apply(monitor, FaultEvent(now, FaultEdge.BEGIN, fault), now)
                if fault.restart_after is not None:
                    self.pending.push(FaultEvent(fault.until, FaultEdge.RESTART, fault))
                ok, line = True, f"applied at mission time {now:.2f} s: {raw}"
            print(f"[fault] live request {raw}: {'applied' if ok else 'refused: ' + line}",
                  flush=True)
            self.live_results[request_id] = (ok, line)
            monitor.answer_fault(request_id, ok, line)

    def fault_process(self, fault: Fault) -> proc.NodeProcess:
        """The process a station or kill fault acts on."""
        target = fault.target or KillTarget.STATION
        if target == KillTarget.RECORDER:
            return self.run.process(NodeKind.RECORDER)
        if target == KillTarget.STATION:
            return self.run.process(NodeKind.GROUND_STATION, _number(fault.formation))
        agent = _number(fault.agent)
        return self.run.process(NodeKind(target), self.run.mission.formation_of(agent).id,
                                agent)

    def restarting(self) -> set[str]:
        """The processes a scheduled ``restart`` will start again."""
        return {self.fault_process(e.fault).label for e in self.pending
                if e.edge == FaultEdge.RESTART and isinstance(e.fault, Fault)}

    def push_uplink_cuts(self, monitor: MissionMonitor, say: str) -> bool:
        """Every running station stops sending on the cut links (either may cover a formation).

        :return: False when a station did not take them (e.g. still starting).
        """
        ok = True
        for p in self.run.processes:
            if p.kind == NodeKind.GROUND_STATION and p.running:
                error = monitor.set_parameter(p.name, "cut_uplinks",
                                              sorted(self.cut_uplinks) or [0])
                if error:
                    ok = False
                    print(f"{say}: {error}", flush=True)
        return ok


def _number(value: int | None) -> int:
    """A fault's quadcopter or formation, which the mission's checks require for its kind."""
    if value is None:
        raise ValueError("a fault without the quadcopter or formation its kind acts on")
    return value
