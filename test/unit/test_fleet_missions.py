"""Generated fleet missions: the layout, numbering, relays and plans, and make_mission.py."""

from __future__ import annotations

import itertools
import math
import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest
from synthetic_runs import tool

from qf_core.vocabulary import FleetPlan, FormationShape, Phase, Scheme
from qf_mission import (
    FleetError,
    Mission,
    check_altitude_separation,
    fleet_mission,
    load_mission,
    parse_mission,
    relay_neighbours,
    relay_range,
    slot_offsets,
)
from qf_mission.fleet import (
    DEFAULT_SPACING,
    MASS,
    MIN_SEPARATION,
    RELAY_RANGE_FACTOR,
)

make_mission = tool("make_mission")

ROOT = Path(__file__).resolve().parents[2]
SIZES = [(1, 1), (2, 3), (7, 7), (20, 10)]
SHAPES = list(FormationShape)


def _mission(formations: int, agents: int, shape: FormationShape = FormationShape.POLYGON,
             spacing: float = DEFAULT_SPACING) -> Mission:
    return parse_mission(fleet_mission(formations, agents, shape, spacing),
                         source=f'fleet {formations}x{agents} {shape}')


def _min_pair_distance(points: list[tuple[float, float, float]]) -> float:
    return min((math.dist(a, b) for a, b in itertools.combinations(points, 2)), default=math.inf)


# --------------------------------------------------------------------------
# The mission as a whole
# --------------------------------------------------------------------------

@pytest.mark.parametrize('shape', SHAPES)
@pytest.mark.parametrize(('formations', 'agents'), SIZES)
def test_generated_missions_pass_every_planner_check(shape: FormationShape, formations: int,
                                                     agents: int) -> None:
    mission = _mission(formations, agents, shape)
    assert mission.formation_ids == tuple(range(1, formations + 1))
    assert [len(f.agents) for f in mission.formations] == [agents] * formations
    assert mission.name == f'fleet-{formations}x{agents}-{shape}'


@pytest.mark.parametrize('shape', SHAPES)
def test_quadcopter_numbers_are_global_and_contiguous(shape: FormationShape) -> None:
    mission = _mission(4, 5, shape)
    for k, formation in enumerate(mission.formations, start=1):
        assert formation.agent_ids == tuple(range((k - 1) * 5 + 1, k * 5 + 1))
    assert [a for f in mission.formations for a in f.agent_ids] == list(range(1, 21))


def test_the_same_arguments_give_the_same_mission() -> None:
    assert fleet_mission(3, 6, 'grid', 7.5) == fleet_mission(3, 6, 'grid', 7.5)


def test_schemes_alternate_across_formations_with_the_papers_masses() -> None:
    mission = _mission(5, 2)
    assert [f.scheme for f in mission.formations] == [
        Scheme.SERVO, Scheme.MODEL_FOLLOWING, Scheme.SERVO, Scheme.MODEL_FOLLOWING, Scheme.SERVO]
    assert all(f.mass == MASS[f.scheme] for f in mission.formations)
    assert MASS == {Scheme.SERVO: 2.0, Scheme.MODEL_FOLLOWING: 3.0}


@pytest.mark.parametrize('shape', SHAPES)
def test_footprints_of_formations_never_overlap_during_the_plan(shape: FormationShape) -> None:
    mission = _mission(9, 6, shape)
    # With an impossible height separation, any overlap at all would be a conflict.
    assert check_altitude_separation(replace(mission, min_altitude_separation=1e6)) is None


def test_twenty_formations_stay_at_reasonable_altitudes() -> None:
    mission = _mission(20, 10)
    tops = [max(leg.end[2] for leg in f.legs) for f in mission.formations]
    assert max(tops) < 120.0
    assert min(f.start[2] for f in mission.formations) > 0.0


def test_servo_formations_fly_one_altitude_separation_above_model_following() -> None:
    first, second = _mission(2, 3).formations
    assert first.start[2] - second.start[2] == 8.0


# --------------------------------------------------------------------------
# Slots and start positions
# --------------------------------------------------------------------------

@pytest.mark.parametrize('shape', SHAPES)
@pytest.mark.parametrize('agents', [2, 3, 4, 7, 10, 49])
@pytest.mark.parametrize('spacing', [MIN_SEPARATION, DEFAULT_SPACING, 7.3333])
def test_slots_are_at_least_the_spacing_apart(shape: FormationShape, agents: int,
                                              spacing: float) -> None:
    offsets = slot_offsets(shape, agents, spacing)
    assert len(offsets) == agents
    assert all(offset[2] == 0.0 for offset in offsets)
    closest = _min_pair_distance(offsets)
    assert closest >= round(spacing, 3) - 1e-9   # the last bits of a float difference
    assert closest >= MIN_SEPARATION
    if shape != FormationShape.POLYGON:
        assert closest == pytest.approx(round(spacing, 3), abs=1e-9)


def test_polygon_of_three_is_a_triangle_pointing_east() -> None:
    offsets = slot_offsets('polygon', 3, 10.0)
    sides = [math.dist(a, b) for a, b in itertools.combinations(offsets, 2)]
    assert sides == pytest.approx([10.0] * 3, abs=3e-3)
    assert offsets[0][1] == 0.0 and offsets[0][0] > 0.0
    assert sum(o[0] for o in offsets) == pytest.approx(0.0, abs=2e-3)  # centred on the VL


def test_single_slot_sits_on_the_virtual_leader() -> None:
    for shape in SHAPES:
        assert slot_offsets(shape, 1, 10.0) == [(0.0, 0.0, 0.0)]


def test_grid_is_as_square_as_possible_with_the_last_row_centred() -> None:
    offsets = slot_offsets('grid', 10, 10.0)
    xs, ys = sorted({o[0] for o in offsets}), sorted({o[1] for o in offsets}, reverse=True)
    assert ys == [10.0, 0.0, -10.0]                       # 3 rows
    assert [o[0] for o in offsets[:4]] == [-15.0, -5.0, 5.0, 15.0]  # 4 columns
    assert [o[0] for o in offsets[8:]] == [-5.0, 5.0]     # last row of 2, centred
    assert len(xs) == 4


def test_line_is_abreast_across_the_direction_of_flight() -> None:
    offsets = slot_offsets('line', 4, 10.0)
    assert offsets == [(0.0, 15.0, 0.0), (0.0, 5.0, 0.0), (0.0, -5.0, 0.0), (0.0, -15.0, 0.0)]


@pytest.mark.parametrize('shape', SHAPES)
def test_quadcopters_start_on_the_ground_half_a_spacing_from_their_slot(
        shape: FormationShape) -> None:
    mission = _mission(3, 4, shape)
    for formation in mission.formations:
        for agent in formation.agents:
            slot = [s + o for s, o in zip(formation.start, agent.offset)]
            assert agent.initial_position[2] == 0.0
            assert math.dist(agent.initial_position[:2], slot[:2]) == pytest.approx(
                DEFAULT_SPACING / 2.0, abs=2e-3)
    starts = [a.initial_position for f in mission.formations for a in f.agents]
    assert _min_pair_distance(starts) >= DEFAULT_SPACING - 2e-3


# --------------------------------------------------------------------------
# Relay graph (eq. 1)
# --------------------------------------------------------------------------

@pytest.mark.parametrize('shape', SHAPES)
@pytest.mark.parametrize(('formations', 'agents'), [(2, 2), (2, 3), (3, 7), (2, 10)])
def test_relay_neighbours_are_near_slots_of_the_same_formation_nearest_first(
        shape: FormationShape, formations: int, agents: int) -> None:
    mission = _mission(formations, agents, shape)
    delta = relay_range(DEFAULT_SPACING)
    assert delta == RELAY_RANGE_FACTOR * DEFAULT_SPACING
    for formation in mission.formations:
        for agent in formation.agents:
            sources = formation.relay_sources(agent.id)
            assert 1 <= len(sources) <= 4
            assert set(sources) <= set(formation.agent_ids)
            distances = [math.dist(agent.offset, formation.agent(j).offset) for j in sources]
            assert all(d < delta for d in distances)
            in_mm = [round(d, 3) for d in distances]
            assert in_mm == sorted(in_mm), 'nearest first, to the millimetre'
            others = [a for a in formation.agents if a.id != agent.id and a.id not in sources]
            assert all(math.dist(agent.offset, a.offset) >= delta for a in others)


def test_polygon_agents_hear_their_two_neighbours_on_the_circle() -> None:
    formation = _mission(1, 6).formation(1)
    assert formation.relay_map == {1: (2, 6), 2: (1, 3), 3: (2, 4), 4: (3, 5), 5: (4, 6),
                                   6: (1, 5)}


def test_a_formation_of_one_has_no_relays() -> None:
    assert _mission(2, 1).formation(2).relay_map == {2: ()}


def test_relay_neighbours_break_ties_by_number() -> None:
    offsets = [(0.0, 0.0, 0.0), (10.0, 0.0, 0.0), (-10.0, 0.0, 0.0)]
    assert relay_neighbours(offsets, [7, 9, 8], 12.5) == {7: [8, 9], 9: [7], 8: [7]}


# --------------------------------------------------------------------------
# Plans
# --------------------------------------------------------------------------

def test_every_formation_flies_join_tracks_with_height_changes_sweep_and_hover() -> None:
    mission = _mission(4, 3)
    for formation in mission.formations:
        phases = [leg.phase for leg in formation.legs]
        assert phases == [Phase.JOIN, Phase.TRACK, Phase.SWEEP, Phase.TRACK, Phase.HOVER]
        climbs = [leg.end[2] - leg.start[2] for leg in formation.legs if leg.phase == Phase.TRACK]
        assert climbs[0] > 0.0 > climbs[1]
        sweep = formation.legs[2]
        assert sweep.period is not None and sweep.period >= mission.min_sweep_period
        assert max(leg.peak_speed for leg in formation.legs) <= mission.max_speed
    durations = {formation.duration for formation in mission.formations}
    assert len(durations) == 1


# --------------------------------------------------------------------------
# Refusals of the generator
# --------------------------------------------------------------------------

@pytest.mark.parametrize(('arguments', 'message'), [
    ({'formations': 0, 'agents': 3}, r'formations: expected an integer >= 1, found 0'),
    ({'formations': 2, 'agents': True}, r'agents: expected an integer >= 1, found True'),
    ({'formations': 2, 'agents': 3, 'shape': 'star'},
     r"shape: expected one of polygon, grid, line, found 'star'"),
    ({'formations': 2, 'agents': 3, 'spacing': 4.0},
     r'spacing: expected at least min_separation = 5 m, found 4.0'),
    ({'formations': 2, 'agents': 3, 'spacing': math.nan}, r'spacing must be a finite number'),
    ({'formations': 2, 'agents': 3, 'name': '-x'}, r"name: expected letters.*found '-x'"),
])
def test_fleet_mission_refuses_bad_arguments_naming_them(arguments: dict[str, object],
                                                         message: str) -> None:
    with pytest.raises(FleetError, match=message):
        fleet_mission(**arguments)  # type: ignore[arg-type]


# --------------------------------------------------------------------------
# make_mission.py
# --------------------------------------------------------------------------

def test_make_mission_writes_a_file_that_load_mission_accepts(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'fleet.yaml'
    assert make_mission.main(['--formations', '3', '--agents', '4', '--shape', 'grid',
                              '--out', str(out)]) == 0
    mission = load_mission(out)
    assert mission.name == 'fleet-3x4-grid'
    assert [a for f in mission.formations for a in f.agent_ids] == list(range(1, 13))
    text = out.read_text(encoding='utf-8')
    assert text.startswith('# Generated by tools/make_mission.py')
    assert '--formations 3 --agents 4 --shape grid --spacing 10' in text
    assert f'wrote {out}' in capsys.readouterr().err
    assert [p.name for p in tmp_path.iterdir()] == ['fleet.yaml'], 'no draft is left behind'


def test_make_mission_writes_to_stdout_without_out(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert make_mission.main(['--formations', '1', '--agents', '3', '--name', 'tri']) == 0
    text = capsys.readouterr().out
    assert '\nmission:\n  name: tri\n' in text
    assert '  - {id: 1, offset: [' in text, 'agents are written one a line'


@pytest.mark.parametrize(('argv', 'option', 'value'), [
    (['--formations', '2', '--agents', '0'], '--agents', "'0'"),
    (['--formations', 'two', '--agents', '3'], '--formations', "'two'"),
    (['--formations', '2', '--agents', '3', '--shape', 'star'], '--shape', "'star'"),
    (['--formations', '2', '--agents', '3', '--spacing', '2'], '--spacing', "'2'"),
    (['--formations', '2', '--agents', '3', '--name', 'a b'], '--name', "'a b'"),
])
def test_make_mission_refuses_bad_arguments_with_exit_2_naming_the_option(
        argv: list[str], option: str, value: str, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stopped:
        make_mission.main([*argv, '--out', str(tmp_path / 'x.yaml')])
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert f'argument {option}: expected' in err and f'found {value}' in err
    assert not (tmp_path / 'x.yaml').exists()


def test_make_mission_refuses_to_overwrite_unless_forced(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'mine.yaml'
    out.write_text('keep me\n', encoding='utf-8')
    with pytest.raises(SystemExit) as stopped:
        make_mission.main(['--formations', '1', '--agents', '2', '--out', str(out)])
    assert stopped.value.code == 2
    assert f'--out: {out} exists; pass --force' in capsys.readouterr().err
    assert out.read_text(encoding='utf-8') == 'keep me\n'
    assert make_mission.main(['--formations', '1', '--agents', '2', '--out', str(out),
                              '--force']) == 0
    assert load_mission(out).name == 'fleet-1x2-polygon'


def test_make_mission_runs_as_a_script(tmp_path: Path) -> None:
    out = tmp_path / 'fleet-2x4.yaml'
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(sys.path)}
    result = subprocess.run([sys.executable, str(ROOT / 'tools' / 'make_mission.py'),
                             '--formations', '2', '--agents', '4', '--out', str(out)],
                            capture_output=True, text=True, env=env, timeout=60, check=False)
    assert result.returncode == 0, result.stderr
    assert len(load_mission(out).formations) == 2


def test_validation_time_of_twenty_formations_of_ten() -> None:
    data = fleet_mission(20, 10)
    started = time.perf_counter()
    mission = parse_mission(data, source='fleet 20x10')
    elapsed = time.perf_counter() - started
    print(f'\nparse_mission of the 20 x 10 fleet mission (200 quadcopters, '
          f'{mission.duration:.1f} s): {elapsed:.3f} s')


@pytest.mark.parametrize(('formations', 'agents'), [(7, 7), (10, 10), (20, 10)])
def test_the_short_plan_passes_every_check_and_ends_in_a_hover(formations: int,
                                                              agents: int) -> None:
    mission = parse_mission(fleet_mission(formations, agents, plan=FleetPlan.SHORT),
                            source=f'fleet {formations}x{agents} short')
    assert mission.duration == pytest.approx(27.0, abs=0.5)
    for formation in mission.formations:
        phases = [leg.phase for leg in formation.legs]
        assert phases == [Phase.JOIN, Phase.TRACK, Phase.HOVER]
    assert fleet_mission(2, 3, plan='short') == fleet_mission(2, 3, plan=FleetPlan.SHORT)


def test_an_unknown_plan_is_refused_by_name() -> None:
    with pytest.raises(FleetError, match=r"plan: expected one of full, short, found 'long'"):
        fleet_mission(1, 1, plan='long')
