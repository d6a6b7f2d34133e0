"""Mission model: derived properties of legs, formations, faults and missions, by hand."""

from __future__ import annotations

import math

import pytest

from qf_core.vocabulary import Phase, Scheme
from qf_mission import (
    AgentSpec,
    Fault,
    FaultKind,
    FormationPlan,
    Leg,
    Mission,
    MissionError,
)

JOIN = Leg(Phase.JOIN, 0.0, 10.0, (0.0, 0.0, 10.0), (0.0, 0.0, 10.0))
SWEEP = Leg(Phase.SWEEP, 10.0, 20.0, (0.0, 0.0, 10.0), (60.0, 0.0, 10.0), speed=3.0,
            amplitude=4.0, period=20.0)
FORMATION = FormationPlan(
    id=2, scheme=Scheme.MODEL_FOLLOWING, mass=3.0,
    agents=(AgentSpec(4, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
            AgentSpec(5, (10.0, 0.0, -1.0), (10.0, 0.0, 0.0))),
    relay_graph=((5, (4,)),), start=(0.0, 0.0, 10.0), yaw=0.0, legs=(JOIN, SWEEP))
MISSION = Mission('model', 5.0, 8.0, 5.0, 4.0, 15.0, 0.5, (FORMATION,))


def test_sweep_peak_speed_adds_the_across_speed_in_quadrature() -> None:
    assert SWEEP.end_time == 30.0
    assert SWEEP.peak_speed == pytest.approx(math.hypot(3.0, 2.0 * math.pi * 4.0 / 20.0))
    assert JOIN.peak_speed == 0.0


def test_formation_properties_follow_its_last_leg_and_agents() -> None:
    assert (FORMATION.duration, FORMATION.end) == (30.0, (60.0, 0.0, 10.0))
    assert FORMATION.agent_ids == (4, 5)
    assert FORMATION.offsets.shape == (2, 3) and FORMATION.offsets[1, 2] == -1.0
    assert FORMATION.relay_map == {4: (), 5: (4,)}
    assert FORMATION.agent(5).initial_position == (10.0, 0.0, 0.0)


def test_unknown_agent_or_formation_is_a_key_error_naming_what_there_is() -> None:
    with pytest.raises(KeyError, match=r'agent 6 is not in formation 2 \(agents \[4, 5\]\)'):
        FORMATION.agent(6)
    with pytest.raises(KeyError, match=r"formation 1 is not in mission 'model' \(formations \[2"):
        MISSION.formation(1)
    with pytest.raises(KeyError, match='agent 1 is not in mission'):
        MISSION.formation_of(1)


def test_fault_lasts_its_duration_or_to_the_end() -> None:
    assert Fault(5.0, FaultKind.CUT_UPLINK, agent=4, duration=2.5).until == 7.5
    assert Fault(5.0, FaultKind.STOP_STATION, formation=2).until == math.inf


def test_words_of_the_model_compare_equal_to_the_file_strings() -> None:
    assert [kind.value for kind in FaultKind] == ['cut_uplink', 'cut_relay', 'stop_station',
                                                  'restart_station', 'kill']
    assert FaultKind.CUT_RELAY == 'cut_relay' and f'{FaultKind.CUT_RELAY}' == 'cut_relay'
    assert FORMATION.scheme == 'model_following' and SWEEP.phase == 'sweep'


def test_mission_error_reads_source_path_detail() -> None:
    error = MissionError('x.yaml', 'formations[0].mass', 'expected a finite number > 0')
    assert str(error) == 'x.yaml: formations[0].mass: expected a finite number > 0'
    assert isinstance(error, ValueError)
    assert (error.source, error.path, error.detail) == ('x.yaml', 'formations[0].mass',
                                                        'expected a finite number > 0')
