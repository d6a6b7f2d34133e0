"""A generated fleet of 49 quadcopters (7 formations of 7) flown in lockstep.

The fleet Crazyswarm flew, from ``make_mission.py --plan short`` (join, one
climbing leg, hover: 27 s of mission time), in the lockstep default layout
(``--layout auto``: per-formation). Lockstep makes the outcome independent of
the machine's load; the real-time factor is printed, not asserted.

Opt-in (``QF_FLEET_TEST=1``, or ``make test-fleet``): 30 s of sim time for 49
quadcopters costs roughly 7 times the paper scenario's 5 CPU seconds per sim
second, several minutes on a quiet 2-core machine and far more on a shared one
(docs/performance.md, "Large fleets in lockstep"), too long for ``make test``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from qf_bringup.processes import DEFAULT_LAYOUTS

from .conftest import ROOT, fly

pytestmark = pytest.mark.skipif(os.environ.get("QF_FLEET_TEST") != "1",
                                reason="49-quadcopter lockstep fleet: QF_FLEET_TEST=1 "
                                       "(make test-fleet); minutes of CPU")

FORMATIONS, AGENTS = 7, 7
TOLERANCE = 0.5  # [m] from the slot at the end, after the 10 s hover
CONTROL_RATE = 100.0  # [Hz] one control per lockstep step


def test_a_generated_fleet_of_49_quadcopters_flies_in_lockstep(tmp_path: Path) -> None:
    mission = tmp_path / "ci_fleet_7x7.yaml"
    subprocess.run([sys.executable, str(ROOT / "tools" / "make_mission.py"),
                    "--formations", str(FORMATIONS), "--agents", str(AGENTS), "--plan", "short",
                    "--name", "ci_fleet_7x7", "--out", str(mission)],
                   check=True, capture_output=True, timeout=120)
    run = fly(str(mission), tmp_path, "--clock", "lockstep", "--tolerance", str(TOLERANCE),
              timeout=7200)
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
    print(f"\n49-quadcopter lockstep fleet: real-time factor x{rtf:.3f}, worst final "
          f"error {worst['final_formation_error']:.3f} m (quad{worst['agent']})")
