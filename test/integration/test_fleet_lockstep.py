"""A generated fleet of 49 quadcopters (7 formations of 7) flown in lockstep.

The fleet Crazyswarm flew, from ``make_mission.py --plan short``, in the
lockstep default layout (``--layout auto``: per-formation), for the plan's
12 s join: every quadcopter flies from its start to its slot. Lockstep makes
the outcome independent of the machine's load; the real-time factor is
printed at the end of ``make test``, not asserted (about 0.12 on a quiet 2-core
machine: some 2 minutes of ``make test``). ``QF_LONG=1`` flies the whole 27 s plan
(join, a climbing leg, hover).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from qf_bringup.processes import DEFAULT_LAYOUTS

from .conftest import ROOT, SUMMARY_PROPERTY, fly

FORMATIONS, AGENTS = 7, 7
TOLERANCE = 0.5  # [m] from the slot at the end: of the join (0.07 m measured), or the hover
DURATION = None if os.environ.get("QF_LONG") == "1" else "12"  # [s] of mission: the join
CONTROL_RATE = 100.0  # [Hz] one control per lockstep step


def test_a_generated_fleet_of_49_quadcopters_flies_in_lockstep(
        tmp_path: Path, record_property: Callable[[str, object], None]) -> None:
    mission = tmp_path / "ci_fleet_7x7.yaml"
    subprocess.run([sys.executable, str(ROOT / "tools" / "make_mission.py"),
                    "--formations", str(FORMATIONS), "--agents", str(AGENTS), "--plan", "short",
                    "--name", "ci_fleet_7x7", "--out", str(mission)],
                   check=True, capture_output=True, timeout=120)
    run = fly(str(mission), tmp_path, "--clock", "lockstep", "--tolerance", str(TOLERANCE),
              *(("--duration", DURATION) if DURATION else ()), timeout=3600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert "declared dead" not in run.stdout, run.stdout[-3000:]
    data = json.loads((run.bag / "summary.json").read_text())
    assert data["clock"] == "lockstep" and data["layout"] == DEFAULT_LAYOUTS["lockstep"]
    quads = data["quads"]
    assert sorted(q["agent"] for q in quads) == list(range(1, FORMATIONS * AGENTS + 1))
    worst = max(quads, key=lambda q: q["final_formation_error"])
    assert worst["final_formation_error"] <= TOLERANCE, worst
    for quad in quads:
        assert quad["control_rate_hz"] == pytest.approx(CONTROL_RATE, abs=1e-6), quad
        assert quad["missed_control_periods"] == 0, quad
    rtf = float(data["real_time_factor"])
    assert rtf > 0
    # a line at the end of make test's output (the issue asks for the figure in CI)
    record_property(SUMMARY_PROPERTY, (
        f"49-quadcopter lockstep fleet ({DURATION or 'whole plan'} s of mission): real-time "
        f"factor x{rtf:.3f}, worst final "
        f"error {worst['final_formation_error']:.3f} m (quad{worst['agent']})"))
