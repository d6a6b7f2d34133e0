"""Both formations fly together through the real ROS graph (paper's scenario, short).

Formation 1 (servo) flies above formation 2 (model following) with overlapping
footprints. Checked from the bag: every quadcopter reaches its slot, the
formation geometry holds during the tracking legs, the height separation is
kept, no two quadcopters come closer than the minimum, and the schemes behave
as configured.
"""

from __future__ import annotations

import numpy as np

from qf_mission import load_mission

from .conftest import ROOT, FlownMission
from .flight_data import flight_grid, norm, positions_on_grid, run

MISSION = load_mission(ROOT / "missions" / "test_two_formations.yaml")
SLOT_TOLERANCE = 0.5  # [m] final distance from the slot
GEOMETRY_TOLERANCE = 1.0  # [m] each agent's deviation from the formation shape while tracking
TRACKING_START = 15.0  # [s] mission time: end of the join


def test_mission_succeeds(two_formations: FlownMission) -> None:
    assert two_formations.returncode == 0, two_formations.stderr[-3000:]


def test_every_quadcopter_reaches_its_slot(two_formations: FlownMission) -> None:
    data = run(two_formations.bag)
    for plan in MISSION.formations:
        for agent in plan.agent_ids:
            status = data.quads[agent].status
            error = float(norm(status.formation_error[-1]))
            assert error < SLOT_TOLERANCE, f"quad{agent} ended {error:.2f} m from its slot"
            assert status.mode[-1] == "tracking"


def test_formation_geometry_holds_during_tracking(two_formations: FlownMission) -> None:
    data = run(two_formations.bag)
    for plan in MISSION.formations:
        agents = list(plan.agent_ids)
        t = flight_grid(data, plan.id, TRACKING_START, plan.duration)
        p = positions_on_grid(data, agents, t)
        offsets = plan.offsets
        shape_error = (p - p.mean(axis=1, keepdims=True)) - (offsets - offsets.mean(axis=0))
        worst = float(norm(shape_error).max())
        assert worst < GEOMETRY_TOLERANCE, f"formation {plan.id} shape off by {worst:.2f} m"


def test_height_separation_and_minimum_distance_are_kept(two_formations: FlownMission) -> None:
    data = run(two_formations.bag)
    upper, lower = MISSION.formation(1), MISSION.formation(2)
    t = flight_grid(data, 1, TRACKING_START, MISSION.duration)
    p_upper = positions_on_grid(data, list(upper.agent_ids), t)
    p_lower = positions_on_grid(data, list(lower.agent_ids), t)
    gap = p_upper[:, :, 2].min(axis=1) - p_lower[:, :, 2].max(axis=1)
    # 0.5 m: the servo's and the reference model's transients on the height change
    assert gap.min() >= MISSION.min_altitude_separation - 0.5, f"height gap {gap.min():.2f} m"
    everyone = np.concatenate([p_upper, p_lower], axis=1)
    distances = norm(everyone[:, :, None, :] - everyone[:, None, :, :])
    distances[:, np.arange(everyone.shape[1]), np.arange(everyone.shape[1])] = np.inf
    assert distances.min() >= MISSION.min_separation, \
        f"two quadcopters {distances.min():.2f} m apart"


def test_servo_tracks_the_command_and_model_following_its_reference_model(
    two_formations: FlownMission,
) -> None:
    data = run(two_formations.bag)
    servo = data.quads[1].status
    assert set(servo.source[servo.mode == "tracking"]) == {"ground_station"}
    # servomechanism: y_r = r, the reference is the commanded slot itself
    tracking = servo.mode == "tracking"
    np.testing.assert_allclose(servo.reference[tracking], servo.commanded[tracking], atol=1e-6)
    # model following: the on-board reference model smooths the command (the join's
    # step), and with command feed-forward (the mission's default) it follows the
    # moving slot of the track leg without the paper's lag
    follower = data.quads[4].status
    joining = (follower.phase == "join") & (follower.mode == "tracking")
    smoothing = norm(follower.reference[joining] - follower.commanded[joining])
    assert smoothing.max() > 0.5, "the reference model should smooth the join"
    moving = follower.phase == "track"
    lag = norm(follower.reference[moving] - follower.commanded[moving])
    assert lag.max() < 0.5, "with feed-forward the reference model follows the moving slot"
    assert all(data.quads[a].scheme == "servo" for a in (1, 2, 3))
    assert all(data.quads[a].scheme == "model_following" for a in (4, 5, 6, 7))


def test_analysis_of_the_run_writes_every_figure_and_agrees_with_the_summary(
    two_formations: FlownMission,
) -> None:
    import json
    import subprocess
    import sys

    result = subprocess.run([sys.executable, str(ROOT / "tools" / "analyze_bag.py"),
                             str(two_formations.bag)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    out = two_formations.bag / "analysis"
    for figure in ("fig08_control_effort", "fig09_tracking", "fig10_joining",
                   "fig11_trajectories_3d",
                   "fig13_hover", "fig14_same_trajectory"):
        assert (out / f"{figure}.png").stat().st_size > 10_000, figure
    assert not (out / "fig12_sweep.png").exists()  # this mission has no sweep
    assert "fig12" in (out / "report.md").read_text()  # ... and the report says so
    metrics = json.loads((out / "metrics.json").read_text())
    summary = json.loads((two_formations.bag / "summary.json").read_text())
    # both read the same statuses: the minimum distance agrees to within one status
    # period of motion
    assert abs(metrics["min_distance"]["distance_m"] - summary["min_distance"]) < 0.5
    assert sorted(metrics["control_effort"]["per_scheme"]) == ["model_following", "servo"]
    # the paper's comparison holds in the graph too: model following spends less
    effort = metrics["control_effort"]["per_scheme"]
    assert effort["model_following"]["integral_u2_mean"] < effort["servo"]["integral_u2_mean"]
