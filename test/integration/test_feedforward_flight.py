"""Command feed-forward on the nonlinear plant in a real graph (lockstep sim time).

Both formations join, then fly a 3 m/s leg (``missions/test_feedforward.yaml``).
With feed-forward on (the mission default) every agent tracks its moving slot, and
the leader ramps its speed up and down at the leg's ends (``leader_blend``) instead
of stepping it: the formation error RMS over the WHOLE moving leg, and the steady
one (from 8 s after the leg start to the final ramp), stay under 0.3 m for both schemes (issue 11),
where the paper's law trails its slot by metres, and model following keeps 0 %
overshoot on the join.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from qf_analysis.loading import load_run
from qf_analysis.metrics import run_metrics

from .conftest import fly

TARGET = 0.3  # [m] formation error RMS while tracking at 3 m/s, whole leg and steady (issue 11)


@pytest.fixture(scope="module")
def tracking(tmp_path_factory: pytest.TempPathFactory) -> dict[int, dict[str, Any]]:
    tmp: Path = tmp_path_factory.mktemp("feedforward")
    run = fly("test_feedforward.yaml", tmp, "--clock", "lockstep", "--layout", "per-formation",
              timeout=900)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    rows = run_metrics(load_run(run.bag))["tracking"]
    for row in rows:
        print(f"formation {row['formation']} ({row['scheme']}, feed-forward "
              f"{row['feedforward']}): RMS {row['rms_m']:.3f} m, steady RMS "
              f"{row['steady_rms_m']:.3f} m, max {row['max_m']:.2f} m, join overshoot "
              f"{row['join_overshoot_pct']} %, effort {row['effort_track']:.1f}")
    return {int(row["formation"]): row for row in rows}


@pytest.mark.parametrize("formation", [1, 2])
def test_feedforward_tracks_a_3_m_s_leader_within_the_target(
        tracking: dict[int, dict[str, Any]], formation: int) -> None:
    row = tracking[formation]
    assert row["feedforward"] is True
    assert row["steady_samples"] > 100
    assert row["samples"] > row["steady_samples"]
    assert row["rms_m"] < TARGET, row  # the whole leg, speed ramps included
    assert row["steady_rms_m"] < TARGET, row
    assert row["max_m"] < 1.5, row  # the ramp transient: no speed step, no lag of 7 m


def test_model_following_keeps_zero_overshoot_on_the_join(
        tracking: dict[int, dict[str, Any]]) -> None:
    row = tracking[2]
    assert row["scheme"] == "model_following"
    assert row["join_overshoot_pct"] is not None
    assert row["join_overshoot_pct"] <= 0.5, row
