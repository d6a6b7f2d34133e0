"""A run whose bag's disk fills up: refused at the start, told at the end (no rclpy).

Recording is not flight-critical. A writer that finds its disk full stops and
closes its file in the room it kept for that (:mod:`qf_bag.writer`); the recorder
then exits with :data:`~qf_bag.errors.DISK_FULL_EXIT` and is not respawned
(:mod:`.crashes`), the containers' parts stop with one line each, and the
quadcopters fly on. At the end of such a run:

* the bag is made readable without more room than it has: joined where the file
  system has room for the joined copy, else its complete files made splits of the
  bag by renaming (:func:`qf_bag.join.keep_unjoined`); never a traceback, never a
  half-written file left behind;
* the summary is that of the bag, so it ends where the recording did; whether every
  quadcopter finished in its slot is judged from the last status the run's monitor
  heard from each (:func:`live_verdict`), which the bag no longer holds;
* :func:`disk_full_line` says what the bag holds, and the run exits with
  :data:`~qf_bag.errors.DISK_FULL_EXIT` when the flight itself went well (1 when it
  did not, as any run).

A disk without room for the recorder's and the containers' reserves and
:data:`START_ROOM` more is refused before anything starts (:func:`room_to_record`).
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Collection, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import yaml

from qf_bag.errors import DISK_FULL_EXIT, is_disk_full
from qf_bag.metadata import METADATA_FILE
from qf_bag.writer import ChunkPolicy, Reserve

START_ROOM: Final = 512 << 10
"""Room for recording [bytes] a run wants beyond its writers' reserves at the start."""


def room_to_record(folder: Path, writers: int) -> str | None:
    """Why ``folder`` cannot take a run's bag, or None when it can.

    The room is tried for real: a file of the writers' reserves plus
    :data:`START_ROOM` is allocated in ``folder`` (``posix_fallocate``) and deleted.

    :param writers: files the run writes at once (the recorder's split, the parts).
    """
    need = writers * ChunkPolicy().reserve_bytes + START_ROOM
    probe = Reserve(folder / f".qf-room-check-{os.getpid()}", 0)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe.grow(need)
    except OSError as error:
        if is_disk_full(error):
            return (f"no room to record in {folder}: a run needs {need >> 10} KiB free to "
                    f"start ({error})")
        return f"cannot record in {folder}: {error}"
    finally:
        probe.release()
    return None


@dataclass(frozen=True)
class Recorded:
    """What a bag holds, from its ``metadata.yaml``.

    :ivar messages: messages in all its splits.
    :ivar until_s: its last message [s since its first]; NaN without messages.
    """

    messages: int
    until_s: float


def recorded(bag: Path) -> Recorded | None:
    """What the bag folder ``bag`` holds; None without a readable ``metadata.yaml``."""
    try:
        info = yaml.safe_load((bag / METADATA_FILE).read_text())["rosbag2_bagfile_information"]
        messages = int(info["message_count"])
        span = int(info["duration"]["nanoseconds"]) * 1e-9
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError):
        return None
    return Recorded(messages, span if messages else math.nan)


def disk_full_line(bag: Path) -> str:
    """The run's last word on a full disk: what the bag holds, and that the flight went on."""
    held = recorded(bag)
    holds = ("no readable messages" if held is None or not held.messages
             else f"{held.messages} messages up to t = {held.until_s:.1f} s")
    return f"qf: disk full at {bag}: the bag holds {holds}; recording stopped, the flight went on"


def live_errors(agents: Mapping[int, Any]) -> dict[int, float]:
    """Agent -> ``||formation_error||`` of the last status the monitor heard [m].

    :param agents: the monitor's latest status per quadcopter (:class:`.monitor.Seen`).
    """
    errors = {}
    for agent, seen in agents.items():
        e = seen.message.formation_error
        errors[agent] = math.sqrt(e.x**2 + e.y**2 + e.z**2)
    return dict(sorted(errors.items()))


def live_verdict(errors: Mapping[int, float], prog: str, *, flown: bool,
                 expected: Collection[int], lost: Collection[int], tolerance: float) -> int:
    """The exit code of a run whose recording stopped on a full disk, judged as
    :func:`.session.verdict` judges a run, from the live status: :data:`DISK_FULL_EXIT`
    when it flew to its end and every quadcopter not lost to kills ended within
    ``tolerance`` [m] of its slot, else 1. Prints the final errors."""
    late = [a for a, e in errors.items() if not e <= tolerance and a not in lost]
    unheard = sorted(set(expected) - set(errors))
    print("qf: at the end, from the live status: "
          + ", ".join(f"quad{a} {e:.2f} m" for a, e in errors.items())
          + " from the slot" + (f"; within {tolerance:g} m" if not late else ""), flush=True)
    if flown and late:
        print(f"{prog}: not within {tolerance:g} m of the slot at the end: "
              f"{', '.join(f'quad{a}' for a in late)}", file=sys.stderr)
    if flown and unheard:
        print(f"{prog}: no status heard from {', '.join(f'quad{a}' for a in unheard)}",
              file=sys.stderr)
    return DISK_FULL_EXIT if flown and not late and not unheard else 1
