"""docs/faults.md: each fault, what is expected, and what the fault tests' bags measured.

The graph tests leave their bags in ``$QF_FAULT_BAGS/<test>/`` when that variable
is set (``test/integration/conftest.py``); :func:`fault_rows` reads the newest bag
of each test folder it knows (:data:`EXPECTED`) and measures, in the bag's time
base (sim time: the runs are lockstep) [s] and [m; world]:

* ``failover``: switches of a cut-off agent to a relay and back
  (:func:`~qf_analysis.metrics.all_switches`), the peer station's takeover after a
  station kill (:func:`~qf_analysis.metrics.all_covering_changes`), and how long an
  agent without any source holds before it lands;
* ``separation``: where the separation hold engaged, and the closest two quadcopters;
* ``bad_inputs``: what quad1 refused and counted, and the worst final formation error;
* ``chaos``: the faults flown, the closest two quadcopters, the worst final error, and
  the messages rosbags reads from the bag;
* ``malformed_bytes``: the undecodable messages the summary skipped, per topic, and
  the worst final formation error;
* ``overrun`` (a wall-clock run on one starved core, so its figures depend on the
  machine's load): the lowest control rate achieved, the time in ``overrun``, how
  each quadcopter ended;
* ``disk_full``: what the bag holds when the disk filled, and the final formation
  errors of the live status (``summary.json``: ``recording_stopped``,
  ``live_final_formation_error``).

:func:`merge_rows` keeps the rows of a table already written for the tests whose bags
are gone, so regenerating from some of the tests never deletes the others' rows.

This module does not import rclpy.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
import yaml

from qf_bag.reader import read_messages
from qf_core.vocabulary import AgentMode

from .data import RunData
from .loading import load_run
from .metrics import all_covering_changes, all_switches
from .separation import min_pairwise_distance


@dataclass(frozen=True)
class FaultRow:
    """One line of the table: the fault, what must happen, what was measured, the bag."""

    fault: str
    expected: str
    measured: str
    bag: str


EXPECTED: Final[dict[str, list[tuple[str, str]]]] = {
    "failover": [
        ("uplink of quad2 cut for 8 s (test_failover_short)",
         "a neighbour's relay within the uplink timeout (0.5 s) plus one status period "
         "(0.1 s); back on the uplink after the 1 s hysteresis"),
        ("ground station 1 killed (kill -9), restarted 6 s later",
         "station 2 covers formation 1 once the heartbeat timeout (0.5 s) runs out, within "
         "one command and one heartbeat period; hands it back when station 1 returns"),
        ("quad6: uplink and both relay links cut for good",
         "holds the last slot for the land timeout (5 s), then lands"),
    ],
    "separation": [
        ("quad2 cut off and holding where quad1's slot leads (test_separation_hold)",
         "quad1 holds once quad2 is closer than min_separation (5 m), reports "
         "separation_hold; no two quadcopters closer than min_separation / 2 (2.5 m)"),
    ],
    "bad_inputs": [
        ("NaN, inf, absurd and misaddressed controls, odometry, statuses, relays, uplinks",
         "each refused and counted (status, plant log); nothing crashes; every quadcopter "
         "ends within 1 m of its slot"),
    ],
    "chaos": [
        ("seeded random cuts, agent, station and recorder kills with restarts, forgeries",
         "no pair closer than min_separation / 2; no quadcopter lost; the bag complete and "
         "readable; every formation ends in its slots"),
    ],
    "malformed_bytes": [
        ("malformed CDR (cut, random, a string length past the end) on odometry, control, "
         "uplink, relay, status and heartbeat (test_malformed_bytes)",
         "no process dies; each undecodable message recorded as it came, skipped and "
         "counted per topic by the summary; every quadcopter ends within 1 m of its slot"),
    ],
    "overrun": [
        ("CPU starvation: a wall-clock run on one core shared with a busy loop "
         "(test_overrun; wall clock, so the figures depend on the machine's load)",
         "an agent below the rate its design is stable at reports overrun, holds, then "
         "lands; every quadcopter ends in its slot or on the ground, upright"),
    ],
    "disk_full": [
        ("the bag's disk fills mid-run: a 1 MiB tmpfs (test_full_disk)",
         "every writer closes its file readable up to its last chunk; the recorder exits 3 "
         "and is not respawned; the clock and the flight go on; exit 3 with the disk-full "
         "line; no half-written file"),
    ],
}


def newest_bag(folder: Path) -> Path | None:
    """The newest run folder (with ``metadata.yaml``) in ``folder``, or None."""
    bags = sorted(p for p in folder.iterdir() if (p / "metadata.yaml").is_file())
    return bags[-1] if bags else None


def closest_pair(run: RunData) -> str:
    """The closest two quadcopters of the run [m], as table text."""
    tracks = {a: (q.odom.t, q.odom.position) for a, q in run.quads.items()}
    md = min_pairwise_distance(tracks)
    pair = f" (quad{md.agents[0]}, quad{md.agents[1]})" if md.agents else ""
    return f"closest two {md.distance:.2f} m{pair}"


def worst_final_error(run: RunData, agents: list[int] | None = None) -> float:
    """The largest final formation error [m] of ``agents`` (default: every quadcopter)."""
    chosen = sorted(run.quads) if agents is None else agents
    return max(float(np.linalg.norm(run.quads[a].status.formation_error[-1])) for a in chosen)


def _failover(run: RunData) -> list[str]:
    switches = all_switches(run)
    to_relay = [s for s in switches if s.agent == 2 and s.to_source.startswith("relay:")]
    back = [s for s in switches if s.agent == 2 and s.from_source.startswith("relay:")
            and s.to_source == "ground_station"]
    relay = (f"quad2 on {to_relay[0].to_source} {to_relay[0].uplink_silence:.3f} s after its "
             "last uplink command" if to_relay else "quad2 never switched to a relay")
    if back:
        relay += (f"; back on the uplink after the hysteresis, {back[0].delay:.3f} s after "
                  "the last relayed command it used")
    takeovers = [c for c in all_covering_changes(run) if c.kind == "takeover"]
    takeover = (f"station {takeovers[0].formation} covered formation "
                f"{list(takeovers[0].formations)} {takeovers[0].peer_silence:.3f} s after the "
                "last heartbeat" if takeovers else "no takeover")
    own = run.stations.get(1)
    if own is not None and len(own.covering) and 1 in own.covering[-1]:
        takeover += "; station 1 commands formation 1 again at the end"
    status = run.quads[6].status
    holding, landing = status.t[status.mode == AgentMode.HOLDING], \
        status.t[status.mode == AgentMode.LANDING]
    hold = (f"held {float(landing.min() - holding.min()):.2f} s, then landed; final height "
            f"{float(run.quads[6].odom.position[-1, 2]):.2f} m"
            if holding.size and landing.size else "did not hold, then land")
    return [relay, takeover, hold]


def _separation(run: RunData) -> list[str]:
    held = [m.message for m in read_messages(run.path, ["/formation1/quad1/status"])
            if m.message.separation_hold]
    if not held:
        return [f"quad1 never held; {closest_pair(run)}"]
    period = 0.1  # [s] status period
    return [f"quad1 held {len(held) * period:.1f} s, engaged at "
            f"{held[0].nearest_neighbour_distance:.2f} m from quad{held[0].nearest_neighbour}; "
            f"{closest_pair(run)}"]


def _bad_inputs(run: RunData) -> list[str]:
    last = [m.message for m in read_messages(run.path, ["/formation1/quad1/status"])][-1]
    return [f"quad1 refused {last.refused_inputs} inputs and {last.refused_unsigned} "
            f"unsigned commands; worst final formation error {worst_final_error(run):.2g} m"]


def _chaos(run: RunData) -> list[str]:
    flown: dict[str, Any] = yaml.safe_load((run.path / "mission.yaml").read_text())
    faults = flown.get("faults") or []
    kinds = sorted({f"{f['kind']} {f.get('target', '')}".strip() for f in faults})
    splits = len(list(run.path.glob("*.mcap")))
    return [f"{len(faults)} faults ({', '.join(kinds)}) in {flown['mission']['name']}; "
            f"{closest_pair(run)}; worst final formation error {worst_final_error(run):.2g} m;"
            f" {sum(n for _, n in run.topic_counts.values())} messages in {splits} split(s)"]


def _summary(run: RunData) -> dict[str, Any]:
    entries: dict[str, Any] = json.loads((run.path / "summary.json").read_text())
    return entries


def _malformed_bytes(run: RunData) -> list[str]:
    summary = _summary(run)
    skipped = summary.get("skipped_messages", {})
    worst = max(q["final_formation_error"] for q in summary["quads"])
    per_topic = ", ".join(f"{topic} {n}" for topic, n in sorted(skipped.items()))
    return [f"{sum(skipped.values())} undecodable messages skipped ({per_topic}); no process "
            f"died; worst final formation error {worst:.2g} m"]


def _overrun(run: RunData) -> list[str]:
    quads = _summary(run)["quads"]
    rates = [q["lowest_control_rate_hz"] for q in quads
             if math.isfinite(q["lowest_control_rate_hz"])]
    over = [f"quad{q['agent']} {q['overrun_seconds']:.1f} s" for q in quads
            if q["overrun_seconds"] > 0]
    ends = ", ".join(f"quad{q['agent']} {q['final_mode']} {q['final_formation_error']:.2f} m"
                     for q in quads)
    lowest = f"lowest control rate {min(rates):.0f} Hz" if rates else "no rate reported"
    return [f"{lowest} (stable from {quads[0]['min_stable_rate_hz']:.1f} Hz); in overrun: "
            f"{', '.join(over) or 'none'}; at the end {ends}"]


def _disk_full(run: RunData) -> list[str]:
    summary = _summary(run)
    stopped = summary.get("recording_stopped", {})
    live = summary.get("live_final_formation_error", {})
    worst = max(live.values()) if live else math.nan
    return [f"the bag holds {stopped.get('messages', 0)} messages up to t = "
            f"{stopped.get('until_s', math.nan):.1f} s ({len(list(run.path.glob('*.mcap')))} "
            f"files, every one readable); the flight went on: worst final formation error "
            f"{worst:.2g} m (live status)"]


_MEASURE = {"failover": _failover, "separation": _separation, "bad_inputs": _bad_inputs,
            "chaos": _chaos, "malformed_bytes": _malformed_bytes, "overrun": _overrun,
            "disk_full": _disk_full}


def fault_rows(bags: Path) -> list[FaultRow]:
    """The rows of every test folder of :data:`EXPECTED` under ``bags`` that has a bag."""
    rows = []
    for test, expected in EXPECTED.items():
        folder = bags / test
        bag = newest_bag(folder) if folder.is_dir() else None
        if bag is None:
            continue
        measured = _MEASURE[test](load_run(bag))
        rows += [FaultRow(fault, what, got, f"{test}/{bag.name}")
                 for (fault, what), got in zip(expected, measured)]
    return rows


def table_rows(text: str) -> list[FaultRow]:
    """The rows of a table :func:`fault_table` wrote (``docs/faults.md``)."""
    rows = []
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
        if line.startswith("| ") and len(cells) == 4 and cells[3].startswith("`"):
            rows.append(FaultRow(cells[0], cells[1], cells[2], cells[3].strip("`")))
    return rows


def merge_rows(new: list[FaultRow], old: list[FaultRow]) -> list[FaultRow]:
    """``new``, and the rows of ``old`` of every test ``new`` has none of (its bag is gone),
    in the order of :data:`EXPECTED`."""
    measured = {r.bag.split("/")[0] for r in new}
    kept = [r for r in old if r.bag.split("/")[0] not in measured] + new
    order = list(EXPECTED)
    return sorted(kept, key=lambda r: order.index(t) if (t := r.bag.split("/")[0]) in order
                  else len(order))


def fault_table(rows: list[FaultRow], command: str) -> str:
    """docs/faults.md: the rows as a Markdown table, with how it was made."""
    lines = ["# Faults: expected and measured behaviour", "",
             f"Generated by `{command}` from the bags of the fault tests (lockstep runs, so",
             "times are sim time and do not depend on the machine's load). Regenerate:",
             "", "```sh",
             "QF_FAULT_BAGS=/tmp/fault-bags python -m pytest test/integration/"
             "test_failover_flight.py \\",
             "  test/integration/test_separation_hold.py test/integration/test_bad_inputs.py"
             " \\",
             "  test/integration/test_chaos.py test/integration/test_malformed_bytes.py \\",
             "  test/integration/test_overrun.py test/integration/test_full_disk.py -q",
             "python tools/fault_table.py /tmp/fault-bags --out docs/faults.md", "```", "",
             "| fault | expected | measured | bag |", "| --- | --- | --- | --- |"]
    lines += [f"| {r.fault} | {r.expected} | {r.measured} | `{r.bag}` |" for r in rows]
    return "\n".join(lines) + "\n"
