"""Which processes of a run are dead on purpose, and when the others are respawned (pure).

A process of a run dies either by a scripted ``kill`` (mission ``faults``, or
``tools/qf_fault.py kill``), or unexpectedly (a crash, an outside ``kill -9``).
A killed process stays dead until its ``restart_after`` has passed (mission
time), or for the rest of the run without one. An unexpected death is
respawned, as ROS launch's ``respawn`` does, after a backoff that doubles with
every death of the same process,

.. math:: d_k = \\min(d_0 \\, 2^{k-1}, d_{max}),\\quad k = 1, 2, \\dots

[s; wall clock of the entry script, since a process restart takes wall time in
either clock], and at most ``limit`` times per process; after that it stays dead
and the run says so. A process that exits saying it stopped for good (the
recorder on a full disk, :data:`qf_bag.errors.DISK_FULL_EXIT`: a respawn would
only lose more) is not respawned either; the run tells :meth:`CrashBook.on_exit`
why, and it is kept in :attr:`CrashBook.stopped`.

No rclpy and no processes here: the run's supervisor
(:class:`qf_bringup.supervisor.Supervisor`) feeds it what it sees and acts on its
answers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final

DEFAULT_RESPAWN_LIMIT: Final = 3
"""Respawns of one process per run (``run_mission.py --respawn-limit``)."""
FIRST_BACKOFF: Final = 1.0  # [s; wall] d_0, before the first respawn
MAX_BACKOFF: Final = 8.0  # [s; wall] d_max


@dataclass(frozen=True)
class Death:
    """What to do about a process found dead.

    :param label: the process.
    :param respawn_at: wall time [s] to start it again; None: it stays dead.
    :param line: what to log about it.
    """

    label: str
    respawn_at: float | None
    line: str


@dataclass
class CrashBook:
    """The dead processes of one run: killed on purpose, or waiting for a respawn.

    :param limit: respawns per process, >= 0 (0: never respawn).
    :param first_backoff: d_0 [s], > 0.
    :param max_backoff: d_max [s], >= d_0.
    :raises ValueError: on a negative limit or non-positive backoffs.
    """

    limit: int = DEFAULT_RESPAWN_LIMIT
    first_backoff: float = FIRST_BACKOFF
    max_backoff: float = MAX_BACKOFF
    killed: set[str] = field(default_factory=set)  #: dead by a scripted kill
    respawns: dict[str, int] = field(default_factory=dict)  #: label -> respawns so far
    due: dict[str, float] = field(default_factory=dict)  #: label -> respawn wall time [s]
    given_up: set[str] = field(default_factory=set)  #: died more than ``limit`` times
    stopped: dict[str, str] = field(default_factory=dict)  #: label -> why it stopped for good

    def __post_init__(self) -> None:
        if self.limit < 0:
            raise ValueError(f"respawn limit: expected an integer >= 0, found {self.limit}")
        if not 0 < self.first_backoff <= self.max_backoff:
            raise ValueError(f"respawn backoff: expected 0 < first ({self.first_backoff:g} s) "
                             f"<= max ({self.max_backoff:g} s)")

    def on_kill(self, label: str) -> None:
        """A scripted kill: ``label`` stays dead until :meth:`on_restart`; no respawn."""
        self.killed.add(label)
        self.due.pop(label, None)

    def on_restart(self, label: str) -> None:
        """``label`` was started again (a scripted restart or a respawn)."""
        self.killed.discard(label)
        self.due.pop(label, None)

    def expected_dead(self, label: str) -> bool:
        """Whether ``label`` is dead on purpose, or its death is known already."""
        return (label in self.killed or label in self.due or label in self.given_up
                or label in self.stopped)

    def on_exit(self, label: str, code: int | None, now: float,
                stopped_for: str | None = None) -> Death:
        """``label`` was found dead at ``now`` [s; wall] and nobody killed it.

        :param code: its exit code (negative: the signal that ended it).
        :param stopped_for: why it stopped for good, when its exit code says so (the
            run knows which codes of which process do): it is not respawned.
        """
        how = f"exit code {code}" if code is not None and code >= 0 else f"signal {-(code or 0)}"
        if stopped_for is not None:
            self.stopped[label] = stopped_for
            return Death(label, None, f"[respawn] {label} stopped: {stopped_for} ({how}); "
                                      "not respawned")
        done = self.respawns.get(label, 0)
        if done >= self.limit:
            self.given_up.add(label)
            why = "respawn is off" if self.limit == 0 else f"respawned {done} times already"
            return Death(label, None, f"[respawn] {label} died unexpectedly ({how}); "
                                      f"{why}: it stays dead")
        self.respawns[label] = done + 1
        delay = min(self.first_backoff * 2.0 ** done, self.max_backoff)
        self.due[label] = now + delay
        return Death(label, now + delay,
                     f"[respawn] {label} died unexpectedly ({how}); respawn {done + 1} of "
                     f"{self.limit} in {delay:g} s")

    def due_now(self, now: float) -> list[str]:
        """The processes whose respawn is due at ``now`` [s; wall], in label order."""
        return sorted(label for label, at in self.due.items() if at <= now)
