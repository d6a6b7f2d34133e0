"""Mission files: every kind of bad file is refused with its field path; shipped missions load."""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path
from typing import Any

import pytest
import yaml

from qf_mission import Mission, MissionError, load_mission, parse_mission
from qf_mission.mission_file import (
    DEFAULT_MAX_SPEED,
    DEFAULT_MIN_SWEEP_PERIOD,
    DEFAULT_SAMPLE_DT,
)

MISSIONS = Path(__file__).resolve().parents[2] / 'missions'

_VALID: dict[str, Any] = {
    'mission': {
        'name': 'unit',
        'min_separation': 5.0,
        'min_altitude_separation': 8.0,
        'footprint_margin': 5.0,
    },
    'formations': [
        {
            'id': 1, 'scheme': 'servo', 'mass': 2.0,
            'agents': [
                {'id': 1, 'offset': [-10, 0, 0], 'initial_position': [-14, 63, 0]},
                {'id': 2, 'offset': [20, -20, 0], 'initial_position': [16, 45, 0]},
                {'id': 3, 'offset': [20, 20, 0], 'initial_position': [25, 77, 0]},
            ],
            'relay_graph': {1: [2, 3], 2: [1, 3], 3: [1, 2]},
            'plan': {
                'start': [0, 60, 10], 'yaw': 0.0,
                'legs': [
                    {'phase': 'join', 'duration': 15},
                    {'phase': 'track', 'to': [30, 60, 30], 'speed': 2.5},
                    {'phase': 'hover', 'duration': 5},
                ],
            },
        },
        {
            'id': 2, 'scheme': 'model_following', 'mass': 3.0,
            'agents': [
                {'id': 4, 'offset': [-50, 20, 0], 'initial_position': [-44, 26, 0]},
                {'id': 5, 'offset': [30, 20, 0], 'initial_position': [36, 14, 0]},
                {'id': 6, 'offset': [-30, -20, 0], 'initial_position': [-34, -26, 0]},
                {'id': 7, 'offset': [50, -20, 0], 'initial_position': [45, -14, 0]},
            ],
            'plan': {
                'start': [0, 0, 10], 'yaw': 0.0,
                'legs': [
                    {'phase': 'join', 'duration': 15},
                    {'phase': 'sweep', 'to': [60, 0, 10], 'speed': 2.0,
                     'amplitude': 5.0, 'period': 20.0},
                    {'phase': 'hover', 'duration': 5},
                ],
            },
        },
    ],
}


def valid() -> dict[str, Any]:
    """A fresh copy of a mission that passes every check."""
    return copy.deepcopy(_VALID)


def refuses(data: Any, path: str, detail: str = '') -> MissionError:
    """Assert ``data`` is refused with ``path`` (literal) followed by ``detail`` (regex)."""
    with pytest.raises(MissionError, match=re.escape(path) + '.*' + detail) as caught:
        parse_mission(data, source='unit.yaml')
    return caught.value


# --------------------------------------------------------------------------
# Accepted missions
# --------------------------------------------------------------------------

def test_valid_mapping_parses_to_frozen_dataclasses_with_defaults() -> None:
    mission = parse_mission(valid(), source='unit.yaml')
    assert isinstance(mission, Mission)
    assert mission.source == 'unit.yaml'
    assert mission.max_speed == DEFAULT_MAX_SPEED
    assert mission.min_sweep_period == DEFAULT_MIN_SWEEP_PERIOD
    assert mission.sample_dt == DEFAULT_SAMPLE_DT
    assert mission.formation_ids == (1, 2)
    assert mission.formation(2).agent_ids == (4, 5, 6, 7)
    assert mission.formation_of(6).id == 2
    assert mission.faults == ()
    with pytest.raises(AttributeError):
        mission.name = 'other'  # type: ignore[misc]


def test_legs_chain_and_track_duration_is_length_over_speed() -> None:
    legs = parse_mission(valid()).formation(1).legs
    assert [leg.phase for leg in legs] == ['join', 'track', 'hover']
    assert legs[1].start == (0.0, 60.0, 10.0)
    assert legs[1].start_time == 15.0
    assert legs[1].duration == pytest.approx(math.hypot(30.0, 20.0) / 2.5, abs=1e-12)
    assert legs[2].start == legs[1].end == (30.0, 60.0, 30.0)
    assert legs[2].start_time == pytest.approx(legs[1].end_time, abs=1e-12)


def test_relay_graph_is_kept_in_order_and_missing_agents_accept_no_relays() -> None:
    data = valid()
    data['formations'][0]['relay_graph'] = {2: [3, 1]}
    formation = parse_mission(data).formation(1)
    assert formation.relay_sources(2) == (3, 1)
    assert formation.relay_sources(1) == ()
    assert formation.relay_map == {1: (), 2: (3, 1), 3: ()}


@pytest.mark.parametrize('path', sorted(MISSIONS.glob('*.yaml')), ids=lambda p: p.name)
def test_every_shipped_mission_loads(path: Path) -> None:
    mission = load_mission(path)
    assert mission.name == path.stem
    assert mission.duration > 0.0


def test_shipped_missions_are_the_expected_set() -> None:
    names = {path.stem for path in MISSIONS.glob('*.yaml')}
    assert {'formation1', 'paper_scenario', 'same_trajectory', 'failover', 'test_short',
            'test_formation1_short'} <= names


def test_paper_scenario_has_the_papers_formations_and_fits_in_180_s() -> None:
    mission = load_mission(MISSIONS / 'paper_scenario.yaml')
    one, two = mission.formation(1), mission.formation(2)
    assert (one.scheme, one.mass, one.agent_ids) == ('servo', 2.0, (1, 2, 3))
    assert (two.scheme, two.mass, two.agent_ids) == ('model_following', 3.0, (4, 5, 6, 7))
    assert [a.offset for a in one.agents] == [(-10, 0, 0), (20, -20, 0), (20, 20, 0)]
    assert [a.offset for a in two.agents] == [(-50, 20, 0), (30, 20, 0), (-30, -20, 0),
                                              (50, -20, 0)]
    assert 'sweep' in [leg.phase for leg in two.legs]
    assert mission.duration < 180.0
    for formation in mission.formations:
        for agent in formation.agents:
            slot = [s + o for s, o in zip(formation.start, agent.offset, strict=True)]
            assert agent.initial_position[2] == 0.0
            assert math.dist(slot, agent.initial_position) <= 15.0


def test_failover_mission_is_the_paper_scenario_plus_its_faults() -> None:
    paper = load_mission(MISSIONS / 'paper_scenario.yaml')
    failover = load_mission(MISSIONS / 'failover.yaml')
    assert failover.formations == paper.formations
    assert [(f.at, f.kind, f.agent, f.formation, f.duration) for f in failover.faults] == [
        (40.0, 'cut_uplink', 2, None, 15.0),
        (60.0, 'cut_uplink', 5, None, 15.0),
        (90.0, 'stop_station', None, 1, None),
        (120.0, 'restart_station', None, 1, None),
    ]


def test_short_test_missions_are_short() -> None:
    both = load_mission(MISSIONS / 'test_short.yaml')
    one = load_mission(MISSIONS / 'test_formation1_short.yaml')
    assert both.formation_ids == (1, 2) and 35.0 <= both.duration <= 45.0
    assert one.formation_ids == (1,) and 25.0 <= one.duration <= 35.0


# --------------------------------------------------------------------------
# Files that are not missions
# --------------------------------------------------------------------------

def test_file_that_is_not_yaml_is_refused(tmp_path: Path) -> None:
    path = tmp_path / 'broken.yaml'
    path.write_text('mission: {name: [unclosed\n')
    with pytest.raises(MissionError, match=re.escape(f'{path}: (file): expected a YAML document')):
        load_mission(path)


def test_file_that_is_not_a_mapping_is_refused(tmp_path: Path) -> None:
    path = tmp_path / 'list.yaml'
    path.write_text('- mission\n- formations\n')
    with pytest.raises(MissionError, match=re.escape('(top level): expected a mission document')):
        load_mission(path)


def test_empty_file_is_refused_as_not_a_mapping(tmp_path: Path) -> None:
    path = tmp_path / 'empty.yaml'
    path.write_text('')
    with pytest.raises(MissionError, match=r'\(top level\).*found null'):
        load_mission(path)


def test_duplicate_yaml_key_is_refused(tmp_path: Path) -> None:
    path = tmp_path / 'dup.yaml'
    twice = '  min_separation: 5.0\n  min_separation: 1\n'
    path.write_text(yaml.safe_dump(valid()).replace('  min_separation: 5.0\n', twice))
    with pytest.raises(MissionError, match="duplicate key 'min_separation'"):
        load_mission(path)


def test_missing_file_is_refused(tmp_path: Path) -> None:
    with pytest.raises(MissionError, match=re.escape('(file): cannot read the mission file')):
        load_mission(tmp_path / 'absent.yaml')


def test_file_round_trip_gives_the_same_mission_as_the_mapping(tmp_path: Path) -> None:
    path = tmp_path / 'unit.yaml'
    path.write_text(yaml.safe_dump(valid()))
    assert load_mission(path).formations == parse_mission(valid()).formations


# --------------------------------------------------------------------------
# Structure: keys, types, values
# --------------------------------------------------------------------------

def test_unknown_top_level_key_is_refused_with_the_allowed_keys() -> None:
    data = valid()
    data['faultz'] = []
    refuses(data, 'faultz', 'allowed keys: mission, formations, faults')


def test_unknown_key_in_mission_header_is_refused() -> None:
    data = valid()
    data['mission']['min_sep'] = 3
    refuses(data, 'mission.min_sep', 'allowed keys: name, min_separation')


def test_unknown_key_in_agent_is_refused() -> None:
    data = valid()
    data['formations'][1]['agents'][2]['mass'] = 3.0
    refuses(data, 'formations[1].agents[2].mass', 'unknown key.*allowed keys: id, offset')


def test_unknown_key_in_leg_is_refused_with_the_keys_of_its_phase() -> None:
    data = valid()
    data['formations'][0]['plan']['legs'][1]['sped'] = 2
    refuses(data, 'formations[0].plan.legs[1].sped', 'allowed keys: phase, to, speed$')


def test_key_of_another_phase_is_refused() -> None:
    data = valid()
    data['formations'][0]['plan']['legs'][1]['amplitude'] = 3.0
    refuses(data, 'formations[0].plan.legs[1].amplitude', 'track leg')


def test_missing_header_field_is_refused() -> None:
    data = valid()
    del data['mission']['min_separation']
    refuses(data, 'mission.min_separation', 'missing')


def test_missing_leg_field_is_refused() -> None:
    data = valid()
    del data['formations'][0]['plan']['legs'][1]['speed']
    refuses(data, 'formations[0].plan.legs[1].speed', 'missing')


def test_missing_plan_is_refused() -> None:
    data = valid()
    del data['formations'][1]['plan']
    refuses(data, 'formations[1].plan', 'missing')


def test_offset_that_is_not_three_numbers_is_refused_with_what_was_found() -> None:
    data = valid()
    data['formations'][0]['agents'][2]['offset'] = [1, 'a', 3]
    error = refuses(data, 'formations[0].agents[2].offset')
    assert str(error) == ("unit.yaml: formations[0].agents[2].offset: expected 3 finite "
                          "numbers within +-1e+06 m, found [1, 'a', 3]")


def test_vector_of_wrong_length_is_refused() -> None:
    data = valid()
    data['formations'][1]['plan']['start'] = [0, 0]
    refuses(data, 'formations[1].plan.start',
            r'expected 3 finite numbers within \+-1e\+06 m, found \[0, 0\]')


def test_string_number_is_refused() -> None:
    data = valid()
    data['formations'][0]['mass'] = '2.0'
    refuses(data, 'formations[0].mass', 'expected a finite number > 0, found str')


def test_bool_is_not_a_number() -> None:
    data = valid()
    data['mission']['footprint_margin'] = True
    refuses(data, 'mission.footprint_margin', 'found bool')


def test_nan_is_refused() -> None:
    data = valid()
    data['mission']['min_separation'] = float('nan')
    refuses(data, 'mission.min_separation', 'expected a finite number')


def test_infinity_in_a_position_is_refused() -> None:
    data = valid()
    data['formations'][0]['plan']['legs'][1]['to'] = [30, float('inf'), 30]
    refuses(data, 'formations[0].plan.legs[1].to', 'expected 3 finite numbers')


def test_nan_from_a_yaml_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / 'nan.yaml'
    path.write_text(yaml.safe_dump(valid()).replace('yaw: 0.0', 'yaw: .nan', 1))
    with pytest.raises(MissionError, match=re.escape('formations[0].plan.yaw: expected a finite')):
        load_mission(path)


def test_zero_duration_is_refused() -> None:
    data = valid()
    data['formations'][0]['plan']['legs'][0]['duration'] = 0
    refuses(data, 'formations[0].plan.legs[0].duration', 'expected a finite number > 0, found 0')


def test_negative_speed_is_refused() -> None:
    data = valid()
    data['formations'][0]['plan']['legs'][1]['speed'] = -1.0
    refuses(data, 'formations[0].plan.legs[1].speed', '> 0, found -1.0')


def test_zero_period_is_refused() -> None:
    data = valid()
    data['formations'][1]['plan']['legs'][1]['period'] = 0.0
    refuses(data, 'formations[1].plan.legs[1].period', '> 0')


def test_zero_mass_is_refused() -> None:
    data = valid()
    data['formations'][1]['mass'] = 0
    refuses(data, 'formations[1].mass', '> 0')


def test_negative_footprint_margin_is_refused() -> None:
    data = valid()
    data['mission']['footprint_margin'] = -1
    refuses(data, 'mission.footprint_margin', '>= 0')


def test_unknown_phase_is_refused() -> None:
    data = valid()
    data['formations'][0]['plan']['legs'][1]['phase'] = 'loiter'
    refuses(data, 'formations[0].plan.legs[1].phase', 'join, track, sweep, hover.*loiter')


def test_unknown_scheme_is_refused() -> None:
    data = valid()
    data['formations'][1]['scheme'] = 'pid'
    refuses(data, 'formations[1].scheme', 'servo, model_following.*pid')


def test_bad_mission_name_is_refused() -> None:
    data = valid()
    data['mission']['name'] = 'my mission/1'
    refuses(data, 'mission.name', 'letters, digits')


def test_null_for_an_optional_key_without_a_default_is_the_same_as_leaving_it_out() -> None:
    data = valid()
    data.update(faults=None, geofence=None, disturbance=None)
    data['formations'][0]['relay_graph'] = None
    without = valid()
    del without['formations'][0]['relay_graph']
    assert parse_mission(data) == parse_mission(without)


def test_null_for_an_optional_key_with_a_default_is_refused() -> None:
    data = valid()
    data['mission']['max_speed'] = None
    refuses(data, 'mission.max_speed', 'expected a finite number > 0, found null None')


def test_a_leg_that_is_no_mapping_or_whose_phase_is_no_word_is_refused() -> None:
    data = valid()
    data['formations'][0]['plan']['legs'][1]['phase'] = 5
    refuses(data, 'formations[0].plan.legs[1].phase', 'expected a leg phase: one of join, '
            'track, sweep, hover, reshape; found 5')
    data['formations'][0]['plan']['legs'][1] = 5
    refuses(data, 'formations[0].plan.legs[1]', r'expected a leg \(a mapping with a phase: '
            r'join, .*\), found int 5')


def test_empty_agent_list_is_refused() -> None:
    data = valid()
    data['formations'][0]['agents'] = []
    refuses(data, 'formations[0].agents', 'non-empty list')


# --------------------------------------------------------------------------
# Identity
# --------------------------------------------------------------------------

def test_duplicate_agent_id_in_one_formation_is_refused() -> None:
    data = valid()
    data['formations'][0]['agents'][2]['id'] = 1
    refuses(data, 'formations[0].agents[2].id', 'already used by formations\\[0\\].agents\\[0\\]')


def test_agent_id_used_in_two_formations_is_refused() -> None:
    data = valid()
    data['formations'][1]['agents'][0]['id'] = 3
    refuses(data, 'formations[1].agents[0].id', 'already used by formations\\[0\\].agents\\[2\\]')


def test_non_integer_agent_id_is_refused() -> None:
    data = valid()
    data['formations'][0]['agents'][0]['id'] = 'quad1'
    refuses(data, 'formations[0].agents[0].id', 'integer >= 1')


def test_duplicate_formation_id_is_refused() -> None:
    data = valid()
    data['formations'][1]['id'] = 1
    refuses(data, 'formations[1].id', 'already defined by formations\\[0\\]')


def test_relay_graph_key_outside_the_formation_is_refused() -> None:
    data = valid()
    data['formations'][0]['relay_graph'] = {4: [1]}
    refuses(data, 'formations[0].relay_graph[4]', 'agents of formation 1: 1, 2, 3')


def test_relay_graph_neighbour_outside_the_formation_is_refused() -> None:
    data = valid()
    data['formations'][0]['relay_graph'] = {1: [2, 5]}
    refuses(data, 'formations[0].relay_graph[1][1]', 'found 5')


def test_relay_to_itself_is_refused() -> None:
    data = valid()
    data['formations'][0]['relay_graph'] = {2: [2]}
    refuses(data, 'formations[0].relay_graph[2][0]', 'itself')


# --------------------------------------------------------------------------
# Plan structure
# --------------------------------------------------------------------------

def test_plan_not_starting_with_join_is_refused() -> None:
    data = valid()
    del data['formations'][0]['plan']['legs'][0]
    refuses(data, 'formations[0].plan.legs[0].phase', 'first leg to be join')


def test_join_after_the_first_leg_is_refused() -> None:
    data = valid()
    data['formations'][0]['plan']['legs'][2]['phase'] = 'join'
    refuses(data, 'formations[0].plan.legs[2].phase', 'join only as the first leg')


def test_track_to_its_own_start_is_refused() -> None:
    data = valid()
    data['formations'][0]['plan']['legs'][1]['to'] = [0, 60, 10]
    refuses(data, 'formations[0].plan.legs[1].to', 'other than the leg start')


def test_track_faster_than_max_speed_is_refused() -> None:
    data = valid()
    data['formations'][0]['plan']['legs'][1]['speed'] = 4.5
    refuses(data, 'formations[0].plan.legs[1].speed', 'max_speed = 4 m/s, found 4.5')


def test_feedforward_track_whose_blended_peak_exceeds_max_speed_is_refused() -> None:
    data = valid()
    data['formations'][0]['plan']['legs'][1]['speed'] = 3.9   # 36.06 m in 9.25 s, peak 4.98
    error = refuses(data, 'formations[0].plan.legs[1].speed',
                    r'peak VL speed \|to - start\| / \(duration - blend\) of at most '
                    r'mission.max_speed = 4 m/s, found 36.0555 m / \(9.245 s - 2 s\) = '
                    r'4.98 m/s')
    assert 'mean speed 3.9 m/s' in error.detail and 'leader_blend' in error.detail
    data['formations'][0]['feedforward'] = False            # constant speed: peak 3.9 m/s
    assert parse_mission(data).formations[0].legs[1].peak_speed == pytest.approx(3.9)
    data['formations'][0]['feedforward'] = True
    data['formations'][0]['leader_blend'] = 0.5             # peak 36.06 / 8.74 = 4.12 m/s
    refuses(data, 'formations[0].plan.legs[1].speed', r'0.5 s\) = 4.12 m/s')
    data['formations'][0]['leader_blend'] = 0.2             # peak 4.0 - : accepted
    leg = parse_mission(data).formations[0].legs[1]
    assert (leg.blend, leg.peak_speed) == (0.2, pytest.approx(36.0555 / 9.04499, rel=1e-5))


def test_leader_blend_must_be_a_nonnegative_number_with_feedforward() -> None:
    data = valid()
    data['formations'][0]['leader_blend'] = -1.0
    refuses(data, 'formations[0].leader_blend', 'expected a finite number >= 0')
    data['formations'][0].update(leader_blend=2.0, feedforward=False)
    refuses(data, 'formations[0].leader_blend', 'only with feedforward: true')


def test_sweep_whose_peak_speed_exceeds_max_speed_is_refused() -> None:
    data = valid()
    sweep = data['formations'][1]['plan']['legs'][1]
    sweep.update(amplitude=10.0, period=15.0)   # 60 m at 2 m/s = 30 s = 4 half periods
    refuses(data, 'formations[1].plan.legs[1].speed', 'peak VL speed')


def test_sweep_period_below_the_bandwidth_bound_is_refused() -> None:
    data = valid()
    data['formations'][1]['plan']['legs'][1]['period'] = 10.0
    refuses(data, 'formations[1].plan.legs[1].period', 'min_sweep_period = 15 s')


def test_sweep_ending_off_its_line_is_refused_with_a_suggested_period() -> None:
    data = valid()
    data['formations'][1]['plan']['legs'][1]['period'] = 25.0   # 30 s = 2.4 half periods
    refuses(data, 'formations[1].plan.legs[1].period', 'whole number of half periods.*try period')


def test_vertical_sweep_is_refused() -> None:
    data = valid()
    data['formations'][1]['plan']['legs'][1]['to'] = [0, 0, 70]
    refuses(data, 'formations[1].plan.legs[1].to', 'horizontal displacement')


# --------------------------------------------------------------------------
# Geometry
# --------------------------------------------------------------------------

def test_two_offsets_of_a_formation_closer_than_min_separation_are_refused() -> None:
    data = valid()
    data['formations'][0]['agents'][2]['offset'] = [18, -17, 0]
    refuses(data, 'formations[0].agents[2].offset', 'found 3.61 m from quadcopter 2')


def test_initial_positions_closer_than_min_separation_are_refused() -> None:
    data = valid()
    data['formations'][1]['agents'][1]['initial_position'] = [16, 47, 0]
    refuses(data, 'formations[1].agents[1].initial_position', 'from quadcopter 2')


def test_slots_of_two_formations_coming_too_close_are_refused() -> None:
    data = valid()
    # Formation 2 holds its join; formation 1 flies quad 1's slot onto quad 5's slot.
    data['formations'][1]['plan']['legs'][0]['duration'] = 60
    data['formations'][0]['plan']['legs'][1]['to'] = [40, 20, 10]
    data['formations'][0]['plan']['legs'][1]['speed'] = 3.0
    error = refuses(data, 'formations[0].plan, formations[1].plan',
                    'min_separation = 5 m apart.*quadcopters 1 and 5 0 m apart')
    assert 'at t = ' in error.detail


def test_overlapping_footprints_without_altitude_separation_are_refused() -> None:
    data = valid()
    # Formation 1 comes over formation 2 only 6 m higher: slots > 5 m apart but < 8 m in height.
    data['formations'][0]['plan']['legs'][1]['to'] = [30, 0, 16]
    data['formations'][0]['plan']['legs'][1]['speed'] = 3.0
    error = refuses(data, 'formations[0].plan, formations[1].plan',
                    'min_altitude_separation = 8 m apart in height')
    assert 'vertical gap of' in error.detail


def test_slot_at_ground_level_is_refused() -> None:
    data = valid()
    data['formations'][0]['plan']['legs'][1]['to'] = [30, 60, 0]
    refuses(data, 'formations[0].plan', 'above the ground')


# --------------------------------------------------------------------------
# Many formations
# --------------------------------------------------------------------------

def stacked(formations: int = 20, agents: int = 10) -> dict[str, Any]:
    """``formations`` formations of ``agents`` quadcopters, stacked 10 m apart in altitude.

    Each formation's slots are a regular grid, 5 wide and 10 m apart, around its VL;
    every VL joins above (0, 0) at 10 m + 10 m per formation, tracks 60 m east at
    2 m/s and hovers, so every footprint overlaps every other all the time and only
    the altitude keeps them apart. The quadcopters start on a 10 m ground grid.
    """
    return {
        'mission': {'name': 'stacked', 'min_separation': 5.0, 'min_altitude_separation': 8.0,
                    'footprint_margin': 5.0},
        'formations': [{
            'id': f + 1, 'scheme': ('servo', 'model_following')[f % 2], 'mass': 2.0,
            'agents': [{'id': agents * f + a + 1,
                        'offset': [10.0 * (a % 5) - 20.0, 10.0 * (a // 5), 0.0],
                        'initial_position': [10.0 * a, 10.0 * f, 0.0]}
                       for a in range(agents)],
            'plan': {'start': [0.0, 0.0, 10.0 + 10.0 * f], 'yaw': 0.0, 'legs': [
                {'phase': 'join', 'duration': 20},
                {'phase': 'track', 'to': [60.0, 0.0, 10.0 + 10.0 * f], 'speed': 2.0},
                {'phase': 'hover', 'duration': 10},
            ]},
        } for f in range(formations)],
    }


def move_formation(data: dict[str, Any], index: int, shift: list[float],
                   altitude: float) -> None:
    """Shift formation ``index``'s plan by ``shift`` in X-Y and fly it at ``altitude``."""
    plan = data['formations'][index]['plan']
    plan['start'] = [plan['start'][0] + shift[0], plan['start'][1] + shift[1], altitude]
    for leg in plan['legs']:
        if 'to' in leg:
            leg['to'] = [leg['to'][0] + shift[0], leg['to'][1] + shift[1], altitude]


def test_twenty_formations_of_ten_stacked_in_altitude_validate() -> None:
    mission = parse_mission(stacked(), source='stacked.yaml')
    assert mission.formation_ids == tuple(range(1, 21))
    assert all(len(formation.agents) == 10 for formation in mission.formations)
    assert mission.formation(20).start == (0.0, 0.0, 200.0)
    assert mission.formation_of(200).id == 20


def test_two_of_twenty_formations_at_one_altitude_over_each_other_are_refused() -> None:
    data = stacked()
    # Formation 13 flies at formation 7's 70 m, 5 m off in x and y: its slots stay
    # 7.07 m from formation 7's, but the footprints overlap with no height between them.
    move_formation(data, 12, [5.0, 5.0], 70.0)
    error = refuses(data, 'formations[6].plan, formations[12].plan',
                    'footprints of formations 7 and 13 overlapping at t = 0 s')
    assert 'vertical gap of 0 m' in error.detail


def test_slots_of_two_of_twenty_formations_flown_onto_each_other_are_refused() -> None:
    data = stacked()
    move_formation(data, 14, [0.0, 0.0], 30.0)   # formation 15 onto formation 3
    refuses(data, 'formations[2].plan, formations[14].plan',
            'quadcopters 21 and 141 0 m apart at t = 0 s')


def test_initial_positions_of_the_last_formation_are_checked_against_the_first() -> None:
    data = stacked()
    data['formations'][19]['agents'][9]['initial_position'] = [31.0, 1.0, 0.0]
    refuses(data, 'formations[19].agents[9].initial_position',
            'found 1.41 m from quadcopter 4 \\(formations\\[0\\].agents\\[3\\]')


# --------------------------------------------------------------------------
# Faults
# --------------------------------------------------------------------------

def test_faults_are_parsed_and_sorted_by_time() -> None:
    data = valid()
    data['faults'] = [
        {'at': 20, 'kind': 'restart_station', 'formation': 2},
        {'at': 10, 'kind': 'stop_station', 'formation': 2},
        {'at': 5, 'kind': 'cut_relay', 'from': 1, 'to': 2, 'duration': 3},
        {'at': 1, 'kind': 'cut_uplink', 'agent': 4},
    ]
    faults = parse_mission(data).faults
    assert [f.kind for f in faults] == ['cut_uplink', 'cut_relay', 'stop_station',
                                        'restart_station']
    assert faults[0].duration is None and faults[0].until == math.inf
    assert (faults[1].from_agent, faults[1].to_agent, faults[1].until) == (1, 2, 8.0)


def test_unknown_fault_kind_is_refused() -> None:
    data = valid()
    data['faults'] = [{'at': 5, 'kind': 'jam_gps', 'agent': 1}]
    refuses(data, 'faults[0].kind', 'cut_uplink, cut_relay, stop_station, restart_station')


def test_fault_with_a_key_of_another_kind_is_refused() -> None:
    data = valid()
    data['faults'] = [{'at': 5, 'kind': 'stop_station', 'formation': 1, 'duration': 10}]
    refuses(data, 'faults[0].duration', 'allowed keys: at, kind, formation')


def test_fault_without_its_target_is_refused() -> None:
    data = valid()
    data['faults'] = [{'at': 5, 'kind': 'cut_uplink'}]
    refuses(data, 'faults[0].agent', 'missing')


def test_fault_on_an_unknown_agent_is_refused() -> None:
    data = valid()
    data['faults'] = [{'at': 5, 'kind': 'cut_uplink', 'agent': 9}]
    refuses(data, 'faults[0].agent', 'found 9')


def test_fault_at_negative_time_is_refused() -> None:
    data = valid()
    data['faults'] = [{'at': -1, 'kind': 'cut_uplink', 'agent': 1}]
    refuses(data, 'faults[0].at', '>= 0')


def test_restart_without_a_stop_is_refused() -> None:
    data = valid()
    data['faults'] = [{'at': 5, 'kind': 'restart_station', 'formation': 1}]
    refuses(data, 'faults[0]', 'earlier stop_station of formation 1')


def test_faults_that_are_not_a_list_are_refused() -> None:
    data = valid()
    data['faults'] = {'at': 5}
    refuses(data, 'faults', 'expected a list of faults')


def test_kill_faults_parse_with_their_target_and_restart() -> None:
    data = valid()
    data['faults'] = [
        {'at': 12, 'kind': 'kill', 'target': 'recorder', 'restart_after': 1},
        {'at': 8, 'kind': 'kill', 'target': 'plant', 'agent': 3},
        {'at': 5, 'kind': 'kill', 'target': 'agent', 'agent': 2, 'restart_after': 4},
        {'at': 6, 'kind': 'kill', 'target': 'station', 'formation': 1},
    ]
    faults = parse_mission(data).faults
    assert [(f.at, f.target, f.agent, f.formation, f.restart_after) for f in faults] == [
        (5, 'agent', 2, None, 4), (6, 'station', None, 1, None), (8, 'plant', 3, None, None),
        (12, 'recorder', None, None, 1)]
    assert faults[0].until == 9 and faults[1].until == math.inf
    assert all(f.kind == 'kill' and f.duration is None for f in faults)


def test_kill_without_a_target_or_with_an_unknown_one_is_refused() -> None:
    data = valid()
    data['faults'] = [{'at': 5, 'kind': 'kill', 'agent': 2}]
    refuses(data, 'faults[0].target', 'agent, plant, station, recorder')
    data['faults'] = [{'at': 5, 'kind': 'kill', 'target': 'gps', 'agent': 2}]
    refuses(data, 'faults[0].target', "found 'gps'")


def test_kill_keys_depend_on_the_target() -> None:
    data = valid()
    data['faults'] = [{'at': 5, 'kind': 'kill', 'target': 'station', 'agent': 2}]
    refuses(data, 'faults[0]', 'formation')
    data['faults'] = [{'at': 5, 'kind': 'kill', 'target': 'recorder', 'agent': 2}]
    refuses(data, 'faults[0].agent', 'allowed keys: at, kind, target, restart_after')
    data['faults'] = [{'at': 5, 'kind': 'kill', 'target': 'agent', 'agent': 9}]
    refuses(data, 'faults[0].agent', 'found 9')


def test_kill_restart_must_be_positive_and_within_the_mission() -> None:
    data = valid()
    data['faults'] = [{'at': 5, 'kind': 'kill', 'target': 'agent', 'agent': 2,
                       'restart_after': 0}]
    refuses(data, 'faults[0].restart_after', '> 0')
    data['faults'][0]['restart_after'] = 1e6
    refuses(data, 'faults[0].restart_after', 'expected a restart within the mission')


def test_kill_of_something_still_dead_is_refused() -> None:
    data = valid()
    data['faults'] = [{'at': 5, 'kind': 'kill', 'target': 'agent', 'agent': 2,
                       'restart_after': 4},
                      {'at': 7, 'kind': 'kill', 'target': 'agent', 'agent': 2}]
    refuses(data, 'faults[1]', r'still dead at t = 7 s \(restarted at t = 9 s\)')
    data['faults'][1]['at'] = 9
    assert len(parse_mission(data).faults) == 2
    data['faults'] = [{'at': 5, 'kind': 'stop_station', 'formation': 1},
                      {'at': 7, 'kind': 'kill', 'target': 'station', 'formation': 1}]
    refuses(data, 'faults[1]', 'stopped at t = 7 s')


def test_a_live_fault_is_checked_as_a_mission_fault_without_its_time() -> None:
    from qf_mission import parse_live_fault

    mission = parse_mission(valid())
    fault = parse_live_fault({'kind': 'kill', 'target': 'agent', 'agent': 2,
                              'restart_after': 3}, mission)
    assert (fault.at, fault.target, fault.agent, fault.restart_after) == (0, 'agent', 2, 3)
    with pytest.raises(MissionError, match=r'live fault: fault.agent: .*found 9'):
        parse_live_fault({'kind': 'kill', 'target': 'plant', 'agent': 9}, mission)
    with pytest.raises(MissionError, match=r'fault.at: a live fault applies now'):
        parse_live_fault({'kind': 'kill', 'target': 'recorder', 'at': 3}, mission)
# --------------------------------------------------------------------------
# Reshape legs
# --------------------------------------------------------------------------

def _with_reshape(**leg: Any) -> dict[str, Any]:
    data = valid()
    data['formations'][0]['plan']['legs'].insert(1, {'phase': 'reshape', 'duration': 8, **leg})
    return data


def test_a_reshape_leg_holds_the_vl_and_flies_into_the_named_shape() -> None:
    formation = parse_mission(_with_reshape(shape='triangle', spacing=20)).formation(1)
    leg = formation.legs[1]
    assert (leg.phase, leg.start_time, leg.duration, leg.shape) == ('reshape', 15.0, 8.0,
                                                                    'triangle')
    assert leg.start == leg.end
    sides = [math.dist(leg.offsets[i], leg.offsets[j]) for i, j in ((0, 1), (1, 2), (0, 2))]
    assert sides == pytest.approx([20.0] * 3)
    assert leg.offsets[0][0] < 0.0  # quadcopter 1, west of the VL, keeps a western slot


def test_a_reshape_leg_whose_slots_cross_is_refused_with_the_pair_and_the_time() -> None:
    swapped = [[20, -20, 0], [-10, 0, 0], [20, 20, 0]]
    refuses(_with_reshape(offsets=swapped), 'formations[0].plan.legs[1]',
            r'quadcopters 1 and 2 come .* m apart \(min_separation 5 m\) at t = \+\d')


@pytest.mark.parametrize(('leg', 'detail'), [
    ({'shape': 'triangle'}, 'missing; a triangle needs a spacing'),
    ({'shape': 'triangle', 'spacing': 20, 'offsets': [[0, 0, 0]]}, 'exactly one of shape'),
    ({'offsets': [[0, 0, 0], [10, 0, 0]]}, r'expected 3 \(one per agent'),
    ({'shape': 'star', 'spacing': 20}, 'expected a shape'),
])
def test_a_reshape_leg_that_cannot_be_flown_is_refused(leg: dict[str, Any],
                                                       detail: str) -> None:
    refuses(_with_reshape(**leg), 'formations[0].plan.legs[1]', detail)


# --------------------------------------------------------------------------
# Repeated plans (plan.repeat)
# --------------------------------------------------------------------------

def _looping(repeat: Any) -> dict[str, Any]:
    """``valid()`` with formation 1's legs after the join closed into a loop (back to
    plan.start) and flown ``repeat`` times."""
    data = valid()
    plan = data['formations'][0]['plan']
    plan['legs'].append({'phase': 'track', 'to': plan['start'], 'speed': 2.5})
    plan['repeat'] = repeat
    return data


def test_repeat_flies_the_legs_after_the_join_again_from_where_the_last_repetition_ended(
        ) -> None:
    once = parse_mission(_looping(1)).formation(1).legs
    thrice = parse_mission(_looping(3)).formation(1).legs
    period = once[-1].end_time - once[1].start_time
    assert [leg.phase for leg in thrice] == ['join'] + ['track', 'hover', 'track'] * 3
    for k in range(3):
        for first, again in zip(once[1:], thrice[1 + 3 * k:4 + 3 * k]):
            assert (again.start, again.end, again.duration) == (first.start, first.end,
                                                                first.duration)
            assert again.start_time == pytest.approx(first.start_time + k * period, abs=1e-9)
    assert all(b.start == a.end and b.start_time == a.end_time
               for a, b in zip(thrice, thrice[1:]))


def test_a_repeated_plan_is_the_plan_with_its_legs_written_out() -> None:
    written = _looping(1)
    legs = written['formations'][0]['plan']['legs']
    legs += copy.deepcopy(legs[1:]) * 2
    assert parse_mission(_looping(3)) == parse_mission(written)


def _drifting_loops(repeat: int) -> dict[str, Any]:
    """Formation 1 passes over formation 2 every 80 s; formation 2 climbs to 25 m (within
    8 m of formation 1's 30 m) every 90 s, while formation 1 is away in its first three
    repetitions, and under it in its fourth."""
    data = valid()
    one, two = data['formations']
    one['plan'] = {'start': [0, 60, 30], 'yaw': 0.0, 'repeat': repeat, 'legs': [
        {'phase': 'join', 'duration': 15},
        {'phase': 'track', 'to': [0, 0, 30], 'speed': 3.0},
        {'phase': 'hover', 'duration': 10},
        {'phase': 'track', 'to': [0, 60, 30], 'speed': 3.0},
        {'phase': 'hover', 'duration': 30}]}
    two['plan'] = {'start': [0, 0, 10], 'yaw': 0.0, 'repeat': repeat, 'legs': [
        {'phase': 'join', 'duration': 15},
        {'phase': 'hover', 'duration': 50},
        {'phase': 'track', 'to': [0, 0, 25], 'speed': 1.0},
        {'phase': 'track', 'to': [0, 0, 10], 'speed': 1.0},
        {'phase': 'hover', 'duration': 10}]}
    return data


def test_a_conflict_of_a_later_repetition_only_is_refused_with_its_time() -> None:
    parse_mission(_drifting_loops(3))
    error = refuses(_drifting_loops(4), 'formations[0].plan, formations[1].plan',
                    'min_altitude_separation')
    time = float(re.search(r'at t = ([\d.]+) s', error.detail)[1])  # type: ignore[index]
    assert time > 15 + 3 * 80  # in formation 1's fourth repetition


def test_repeated_legs_that_do_not_end_at_the_start_are_refused() -> None:
    data = valid()
    data['formations'][0]['plan']['repeat'] = 2
    refuses(data, 'formations[0].plan.repeat',
            r'to end at plan.start \[0.0, 60.0, 10.0\].*found them ending at '
            r'\[30.0, 60.0, 30.0\]; add a leg back to plan.start')


@pytest.mark.parametrize('count', [0, -1, 1.5, True, 'twice', None, [2]])
def test_a_repeat_that_is_no_count_is_refused(count: Any) -> None:
    refuses(_looping(count), 'formations[0].plan.repeat', 'an integer >= 1')


def test_a_repeat_of_only_the_join_is_refused() -> None:
    data = _looping(2)
    del data['formations'][0]['plan']['legs'][1:]
    refuses(data, 'formations[0].plan.repeat', 'legs after the join to repeat')


@pytest.mark.parametrize(('count', 'detail'), [
    (10_000, r'end by t = 86400 s, found 15 s of join \+ 10000 x 33.84'),
    (10**400, 'at most 100000 legs'),
])
def test_a_repeat_beyond_the_bounds_is_refused_before_it_is_flown_out(
        count: int, detail: str) -> None:
    refuses(_looping(count), 'formations[0].plan.repeat', detail)


def test_the_soak_loops_the_papers_plan_for_more_than_two_hours() -> None:
    paper, soak = load_mission(MISSIONS / 'paper_scenario.yaml'), load_mission(
        MISSIONS / 'soak.yaml')
    assert soak.duration >= 7200.0
    for formation in soak.formations:
        flown = paper.formation(formation.id).legs
        loop = len(flown) - 1 + {1: 3, 2: 1}[formation.id]  # the paper's legs, the way back
        assert (len(formation.legs) - 1) % loop == 0
        for k in range(1, len(formation.legs), loop):
            legs = formation.legs[k:k + loop]
            assert [(leg.phase, leg.start, leg.end) for leg in legs[:len(flown) - 1]] == [
                (leg.phase, leg.start, leg.end) for leg in flown[1:]]
            assert legs[-1].end == formation.start
