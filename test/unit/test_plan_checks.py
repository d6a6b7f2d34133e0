"""Whole-mission checks on built missions: check_plan and the pair scan it uses."""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from qf_mission import MissionError, check_plan, load_mission
from qf_mission.separation import first_close_pair

MISSIONS = Path(__file__).resolve().parents[2] / 'missions'


def test_check_plan_accepts_every_shipped_mission() -> None:
    for path in sorted(MISSIONS.glob('*.yaml')):
        check_plan(load_mission(path))


def test_check_plan_refuses_a_changed_mission_under_its_own_source() -> None:
    mission = load_mission(MISSIONS / 'paper_scenario.yaml')
    with pytest.raises(MissionError) as caught:
        check_plan(replace(mission, min_altitude_separation=30.0))
    assert caught.value.source == str(MISSIONS / 'paper_scenario.yaml')
    assert caught.value.path == 'formations[0].plan, formations[1].plan'
    assert 'footprints of formations 1 and 2 overlapping' in caught.value.detail


def test_check_plan_refuses_start_positions_before_the_plan() -> None:
    mission = load_mission(MISSIONS / 'paper_scenario.yaml')
    # Also too little altitude separation, but the start positions are checked first.
    mission = replace(mission, min_separation=100.0, min_altitude_separation=30.0)
    with pytest.raises(MissionError, match=re.escape('formations[0].agents[1].initial_position')):
        check_plan(mission)


def test_first_close_pair_scans_each_point_against_the_earlier_ones() -> None:
    points = [[0, 0, 0], [10, 0, 0], [20, 0, 0], [10, 3, 0], [0, 1, 0]]
    assert first_close_pair(points, 5.0) == (3, 1, 3.0)     # before (4, 0), 1 m apart
    assert first_close_pair(points, 1.0) is None            # closer than, not equal
    assert first_close_pair(points[:1], 5.0) is None


def test_first_close_pair_is_the_first_of_a_plain_pairwise_scan() -> None:
    rng = np.random.default_rng(3)
    points = rng.uniform(-100.0, 100.0, (50, 3))
    scan = next((i, j, math.dist(points[i], points[j])) for i in range(len(points))
                for j in range(i) if math.dist(points[i], points[j]) < 40.0)
    assert first_close_pair(points, 40.0) == scan
