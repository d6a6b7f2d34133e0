"""The planner's checks of an in-flight reshape and of membership changes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from qf_core.vocabulary import SlotShape
from qf_mission.reshape import (
    ReshapeError,
    SlotTable,
    assign_slots,
    check_transition,
    requested_offsets,
    shape_offsets,
    smooth_step,
)
from qf_mission.separation import footprint

TRIANGLE = np.array([[-10.0, 0.0, 0.0], [20.0, -20.0, 0.0], [20.0, 20.0, 0.0]])
MEMBERS = (1, 2, 3)


def hovering(z: float = 20.0):  # noqa: ANN201 - a small VL path for the checks
    return lambda tau: np.array([0.0, 0.0, z])


def table_to(target: np.ndarray, duration: float = 10.0) -> SlotTable:
    return SlotTable.fixed(MEMBERS, TRIANGLE, SlotShape.MISSION).reshaped(
        target, SlotShape.CUSTOM, 5.0, duration)


def test_smooth_step_starts_and_ends_at_rest() -> None:
    assert_allclose(smooth_step(np.array([-1.0, 0.0, 0.5, 1.0, 2.0])), [0, 0, 0.5, 1, 1])
    h = 1e-6  # σ'(0) = σ'(1) = 0
    assert abs(float(smooth_step(h)) / h) < 1e-5
    assert abs((1.0 - float(smooth_step(1.0 - h))) / h) < 1e-5


def test_table_interpolates_from_where_it_is_to_the_target() -> None:
    line = shape_offsets(SlotShape.LINE, 3, 12.0)
    table = table_to(line)
    assert_allclose(table.at(5.0), TRIANGLE)
    assert_allclose(table.at(10.0), (TRIANGLE + line) / 2.0)
    assert_allclose(table.at(15.0), line)
    assert table.reshaping(14.9) and not table.reshaping(15.0)
    # a reshape started mid-transition starts where the slots are
    again = table.reshaped(TRIANGLE, SlotShape.MISSION, 10.0, 4.0)
    assert_allclose(again.at(10.0), (TRIANGLE + line) / 2.0)


def test_named_shapes_have_the_spacing_between_neighbours() -> None:
    tri = shape_offsets(SlotShape.TRIANGLE, 3, 15.0)
    sides = [np.linalg.norm(tri[i] - tri[(i + 1) % 3]) for i in range(3)]
    assert_allclose(sides, [15.0] * 3)
    par = shape_offsets(SlotShape.PARALLELOGRAM, 4, 10.0)
    assert_allclose([np.linalg.norm(par[k] - par[(k + 1) % 4]) for k in range(4)], [10.0] * 4)
    assert_allclose(par.mean(axis=0), 0.0, atol=1e-12)


@pytest.mark.parametrize(("shape", "count", "spacing", "match"), [
    ("triangle", 4, 10.0, "expected a formation of 3 agents, found 4"),
    ("parallelogram", 3, 10.0, "expected a formation of 4 agents, found 3"),
    ("line", 3, -1.0, "spacing: expected a finite number > 0"),
    ("star", 3, 10.0, "shape: expected one of triangle, parallelogram, line, polygon, grid"),
])
def test_a_shape_request_that_cannot_be_built_names_why(shape: str, count: int, spacing: float,
                                                         match: str) -> None:
    with pytest.raises(ReshapeError, match=match):
        shape_offsets(shape, count, spacing)


def test_explicit_offsets_need_one_per_agent() -> None:
    with pytest.raises(ReshapeError, match=r"expected 3 \(one per agent, in the order "
                                           r"\[1, 2, 3\]\), found 2"):
        requested_offsets("", [(0.0, 0.0, 0.0), (10.0, 0.0, 0.0)], 0.0, MEMBERS)
    offsets, shape = requested_offsets("", TRIANGLE.tolist(), 0.0, MEMBERS)
    assert shape == SlotShape.CUSTOM and offsets.shape == (3, 3)


def test_a_shrinking_formation_is_accepted_with_its_closest_pair() -> None:
    check = check_transition(table_to(0.5 * TRIANGLE), hovering(), min_separation=5.0, dt=0.1)
    assert check.accepted, check.reason
    assert check.closest == pytest.approx(0.5 * math.hypot(30.0, 20.0))  # quads 1 and 2


def test_slots_whose_paths_cross_on_the_way_to_a_line_are_refused() -> None:
    # 2 -> (0, 0) and 3 -> (0, -12) cut through each other's way
    check = check_transition(table_to(shape_offsets(SlotShape.LINE, 3, 12.0)), hovering(),
                             min_separation=5.0, dt=0.1)
    assert not check.accepted and check.agents == (2, 3)


def test_crossing_slots_are_refused_with_the_pair_and_the_time() -> None:
    swapped = TRIANGLE[[1, 0, 2]]  # quadcopters 1 and 2 exchange slots: they meet halfway
    check = check_transition(table_to(swapped), hovering(), min_separation=5.0, dt=0.1)
    assert not check.accepted
    assert check.agents == (1, 2)
    assert "quadcopters 1 and 2" in check.reason and "min_separation" in check.reason
    # the slots approach symmetrically: below 5 m from the first sample where
    # |1 - 2 σ(τ/T)| * |Δ1 - Δ2| < 5
    gap0 = float(np.linalg.norm(TRIANGLE[0] - TRIANGLE[1]))
    taus = np.arange(0.0, 10.0001, 0.1)
    first = taus[np.abs(1.0 - 2.0 * smooth_step(taus / 10.0)) * gap0 < 5.0][0]
    assert check.time == pytest.approx(first)
    assert f"t = +{first:.2f} s" in check.reason


def test_a_slot_taken_below_the_ground_is_refused() -> None:
    low = TRIANGLE.copy()
    low[2, 2] = -25.0
    check = check_transition(table_to(low), hovering(20.0), min_separation=5.0, dt=0.5)
    assert not check.accepted and check.agents == (3,)
    assert "below the ground" in check.reason
    assert check_transition(table_to(low), hovering(20.0), min_separation=5.0, dt=0.5,
                            check_ground=False).accepted


def test_the_altitude_separation_to_the_other_formation_is_kept() -> None:
    lowered = TRIANGLE.copy()
    lowered[:, 2] = -6.0  # the formation descends 6 m towards the other, 8 m below it

    def other(tau: float):  # noqa: ANN202
        return 12.0, footprint([0.0, 0.0], TRIANGLE, 5.0)

    check = check_transition(table_to(lowered), hovering(20.0), min_separation=5.0, dt=0.1,
                             other=other, min_altitude_separation=8.0, footprint_margin=5.0)
    assert not check.accepted and "altitude separation" in check.reason
    # the gap 8 - 6 σ drops below 8 m at the first sample after τ = 0
    assert check.time == pytest.approx(0.1)
    assert check_transition(table_to(lowered), hovering(30.0), min_separation=5.0, dt=0.1,
                            other=other, min_altitude_separation=8.0,
                            footprint_margin=5.0).accepted


def test_members_join_and_leave_where_the_others_are() -> None:
    table = SlotTable.fixed(MEMBERS, TRIANGLE, SlotShape.MISSION)
    joined = table.with_member(8, (0.0, 30.0, 0.0), 12.0)
    assert joined.members == (1, 2, 3, 8)
    assert_allclose(joined.offset_of(8, 50.0), [0.0, 30.0, 0.0])
    left = joined.without_member(2)
    assert left.members == (1, 3, 8) and left.offset_of(2, 20.0) is None
    assert_allclose(left.at(20.0), TRIANGLE[[0, 2]].tolist() + [[0.0, 30.0, 0.0]])
    assert math.isinf(check_transition(SlotTable.fixed((1,), TRIANGLE[:1], "x"), hovering(),
                                       min_separation=5.0, dt=1.0).closest)


def test_a_named_shape_goes_to_the_agents_by_least_travel() -> None:
    east = shape_offsets(SlotShape.TRIANGLE, 3, 15.0)  # slot 0 east, the others west
    assert not check_transition(table_to(east), hovering(), min_separation=5.0,
                                dt=0.1).accepted  # in the shape's order: 1 and 3 cross
    assigned = assign_slots(TRIANGLE, east)
    assert assigned[0][0] < 0.0  # quadcopter 1, the western one, takes a western slot
    assert sorted(map(tuple, assigned.tolist())) == sorted(map(tuple, east.tolist()))
    table = SlotTable.fixed(MEMBERS, TRIANGLE, SlotShape.MISSION).reshaped(
        assigned, SlotShape.TRIANGLE, 0.0, 6.0)
    assert check_transition(table, hovering(), min_separation=5.0, dt=0.1).accepted
