"""Geofence: the pure fence, its mission-file field with field paths, and the plan checks."""

from __future__ import annotations

import copy
import re
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from test_mission_validation import valid

from qf_core.vocabulary import FenceShape
from qf_mission import MissionError, parse_mission
from qf_mission.geofence import (
    Geofence,
    GeofenceError,
    fence_from_parameters,
)

BOX = Geofence(FenceShape.BOX, (-10.0, 10.0, -5.0, 5.0), 30.0)
CYLINDER = Geofence(FenceShape.CYLINDER, (0.0, 0.0, 10.0), 30.0)


def test_a_point_inside_the_box_is_left_where_it_is() -> None:
    point = np.array([3.0, -4.0, 12.0])
    assert BOX.contains(point)
    assert_array_equal(BOX.clamp(point), point)


def test_a_point_outside_the_box_is_clamped_onto_its_faces_and_the_ceiling() -> None:
    assert not BOX.contains([12.0, -7.0, 35.0])
    assert_array_equal(BOX.clamp([12.0, -7.0, 35.0]), [10.0, -5.0, 30.0])
    assert_array_equal(BOX.clamp([0.0, 0.0, -2.0]), [0.0, 0.0, 0.0])  # the ground


def test_a_point_outside_the_cylinder_is_moved_radially_onto_its_wall() -> None:
    assert not CYLINDER.contains([6.0, 8.0001, 5.0])
    assert_allclose(CYLINDER.clamp([12.0, 16.0, 5.0]), [6.0, 8.0, 5.0])
    assert CYLINDER.contains(CYLINDER.clamp([-30.0, 1.0, 50.0]))


def test_the_boundary_and_the_ground_belong_to_the_fence() -> None:
    assert BOX.contains([10.0, 5.0, 0.0]) and BOX.contains([-10.0, -5.0, 30.0])
    assert CYLINDER.contains([10.0, 0.0, 0.0])


@pytest.mark.parametrize('shape, bounds, ceiling, message', [
    (FenceShape.BOX, (1.0, -1.0, 0.0, 1.0), 10.0, 'x_min < x_max'),
    (FenceShape.BOX, (0.0, 1.0, 0.0), 10.0, r'expected shape \(4,\)'),
    (FenceShape.CYLINDER, (0.0, 0.0, 0.0), 10.0, 'radius > 0'),
    (FenceShape.CYLINDER, (0.0, 0.0, 5.0), -1.0, 'ceiling above the floor'),
    (FenceShape.CYLINDER, (0.0, float('nan'), 5.0), 10.0, 'finite'),
])
def test_a_malformed_fence_is_refused(shape: FenceShape, bounds: tuple[float, ...],
                                      ceiling: float, message: str) -> None:
    with pytest.raises(GeofenceError, match=message):
        Geofence(shape, bounds, ceiling)


def test_the_fence_round_trips_through_its_node_parameters() -> None:
    for fence in (BOX, CYLINDER):
        p = fence.parameters()
        assert fence_from_parameters(str(p['geofence_shape']), p['geofence_bounds'],  # type: ignore[arg-type]
                                     p['geofence_ceiling']) == fence  # type: ignore[arg-type]
    assert fence_from_parameters('none', (0.0,), 0.0) is None
    with pytest.raises(GeofenceError, match='expected one of none, box, cylinder'):
        fence_from_parameters('sphere', (0.0,), 10.0)


# -- mission file --------------------------------------------------------------

def fenced(fence: Any) -> dict[str, Any]:
    data = valid()
    data['geofence'] = copy.deepcopy(fence)
    return data


WIDE_BOX = {'box': {'x': [-100, 150], 'y': [-60, 120]}, 'ceiling': 40}


def refuses(data: Any, path: str, detail: str = '') -> MissionError:
    with pytest.raises(MissionError, match=re.escape(path) + '.*' + detail) as caught:
        parse_mission(data, source='unit.yaml')
    return caught.value


def test_a_mission_without_geofence_has_none() -> None:
    assert parse_mission(valid()).geofence is None


def test_a_box_and_a_cylinder_that_hold_the_plan_are_accepted() -> None:
    box = parse_mission(fenced(WIDE_BOX)).geofence
    assert box == Geofence(FenceShape.BOX, (-100.0, 150.0, -60.0, 120.0), 40.0)
    cylinder = {'cylinder': {'centre': [30, 30], 'radius': 140}, 'ceiling': 40}
    fence = parse_mission(fenced(cylinder)).geofence
    assert fence == Geofence(FenceShape.CYLINDER, (30.0, 30.0, 140.0), 40.0)


def test_a_slot_above_the_ceiling_is_refused_naming_formation_agent_and_time() -> None:
    low = dict(WIDE_BOX, ceiling=25)
    error = refuses(fenced(low), 'formations[0].plan', 'inside the geofence')
    assert 'formation 1 quadcopter 1' in error.detail and 't = ' in error.detail


def test_a_slot_beyond_the_box_is_refused() -> None:
    narrow = {'box': {'x': [-100, 100], 'y': [-60, 120]}, 'ceiling': 40}
    error = refuses(fenced(narrow), 'formations[1].plan', 'inside the geofence')
    assert 'formation 2 quadcopter 7' in error.detail


def test_an_initial_position_outside_the_fence_is_refused() -> None:
    data = fenced(WIDE_BOX)
    data['formations'][0]['agents'][1]['initial_position'] = [16, -70, 0]
    refuses(data, 'formations[0].agents[1].initial_position', 'start inside the geofence')


@pytest.mark.parametrize('fence, path, detail', [
    ({'ceiling': 40}, 'geofence', 'exactly one of box, cylinder, found none'),
    ({'box': {'x': [0, 1], 'y': [0, 1]}, 'cylinder': {'centre': [0, 0], 'radius': 1},
      'ceiling': 4}, 'geofence', 'exactly one of box, cylinder, found box, cylinder'),
    ({'box': {'x': [0, 1], 'y': [0, 1]}}, 'geofence.ceiling', 'missing'),
    ({'box': {'x': [1, 0], 'y': [0, 1]}, 'ceiling': 4}, 'geofence.box.x', 'min < max'),
    ({'box': {'x': [0, 1]}, 'ceiling': 4}, 'geofence.box.y', 'missing'),
    ({'cylinder': {'centre': [0], 'radius': 1}, 'ceiling': 4}, 'geofence.cylinder.centre',
     '2 finite numbers'),
    ({'cylinder': {'centre': [0, 0], 'radius': -1}, 'ceiling': 4},
     'geofence.cylinder.radius', '> 0'),
    ({'box': {'x': [0, 1], 'y': [0, 1]}, 'ceiling': float('nan')}, 'geofence.ceiling',
     'finite'),
    ({'box': {'x': [0, 1], 'y': [0, 1]}, 'ceiling': 4, 'floor': 1}, 'geofence.floor',
     'unknown key'),
])
def test_a_malformed_geofence_field_is_refused_with_its_path(fence: Any, path: str,
                                                             detail: str) -> None:
    refuses(fenced(fence), path, detail)
