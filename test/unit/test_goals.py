"""An operator's goals: built as legs, checked as mission legs are, followed to their end."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from qf_core.vocabulary import AgentMode, Phase, StationAction
from qf_ground_station.commander import FormationCommander
from qf_ground_station.goal_runner import (
    PREEMPTED,
    REFUSED,
    GoalLimits,
    GoalOutcome,
    GoalRequest,
    GoalRunner,
)
from qf_mission import MissionError, load_mission, parse_mission
from qf_mission.goals import check_goal, path_goal, takeoff_goal

ROOT = Path(__file__).resolve().parents[2]
MISSION = load_mission(ROOT / "missions" / "interactive.yaml")
F1, F2 = MISSION.formation(1), MISSION.formation(2)
LIMITS = GoalLimits(goal_speed=2.0, takeoff_duration=20.0, goal_tolerance=1.0,
                    goal_settle_timeout=10.0)


def test_an_interactive_formation_waits_at_its_ground_point_with_no_plan() -> None:
    assert MISSION.interactive and math.isinf(MISSION.duration)
    assert F1.interactive and F1.legs == ()
    # the mean of initial_position - offset, at z = 0
    expected = np.mean([np.subtract(a.initial_position, a.offset) for a in F1.agents], axis=0)
    assert F1.start == pytest.approx((expected[0], expected[1], 0.0))


def test_a_plan_that_is_a_word_other_than_interactive_is_refused_by_its_field() -> None:
    import yaml
    raw = yaml.safe_load((ROOT / "missions" / "interactive.yaml").read_text())
    raw["formations"][1]["plan"] = "interactiv"
    with pytest.raises(MissionError) as error:
        parse_mission(raw)
    assert error.value.path == "formations[1].plan" and "'interactive'" in error.value.detail


def test_a_planned_and_an_interactive_formation_load_together() -> None:
    paper = load_mission(ROOT / "missions" / "paper_scenario.yaml")
    mixed = replace(paper, formations=(paper.formation(1), replace(F2, id=2)))
    assert mixed.interactive and mixed.planned().formations == (paper.formation(1),)


def _slots(plan: object) -> object:
    from qf_mission.reshape import SlotTable
    return SlotTable.fixed(plan.agent_ids, plan.offsets, "mission")  # type: ignore[attr-defined]


def test_a_takeoff_in_the_air_to_the_height_it_is_at_hovers_where_the_leader_is() -> None:
    here = np.array([1.0, 2.0, 20.0004])  # within MIN_LEG_LENGTH of 20 m
    goal = takeoff_goal(F1, 30.0, here, 0.0, 20.0, 10.0, on_ground=False)
    assert [leg.phase for leg in goal.legs] == [Phase.HOVER]
    assert goal.trajectory.sample(35.0).position == pytest.approx(here)  # its legs chain


def test_takeoff_from_the_ground_is_a_join_above_the_ground_point() -> None:
    goal = takeoff_goal(F1, 0.0, np.array(F1.start), 0.0, 30.0, 20.0, on_ground=True)
    assert [leg.phase for leg in goal.legs] == [Phase.JOIN]
    assert goal.end == pytest.approx([F1.start[0], F1.start[1], 30.0]) and goal.end_time == 20.0
    assert check_goal(goal, MISSION, _slots(F1), None).accepted  # type: ignore[arg-type]


def test_a_go_to_flies_at_its_cruise_speed_from_where_the_leader_is() -> None:
    here = np.array([0.0, 60.0, 30.0])
    goal = path_goal(StationAction.GO_TO, F1, 40.0, here, 0.0, [(60.0, 60.0, 30.0)], 3.0)
    (leg,) = goal.legs
    assert leg.start_time == 40.0 and leg.peak_speed == pytest.approx(3.0)
    sample = goal.trajectory.sample(40.0)
    assert sample.position == pytest.approx(here)  # continuous: starts where the VL is
    assert goal.trajectory.sample(goal.end_time + 1.0).phase == Phase.DONE
    assert goal.distance_left(40.0, here) == pytest.approx(60.0)


def test_a_follow_path_chains_its_legs_and_counts_what_is_left() -> None:
    here = np.array([0.0, 60.0, 30.0])
    path = [(30.0, 60.0, 30.0), (30.0, 90.0, 30.0), (0.0, 90.0, 30.0)]
    goal = path_goal(StationAction.FOLLOW_PATH, F1, 10.0, here, 0.0, path, 2.0)
    assert len(goal.legs) == 3 and goal.end == pytest.approx(path[-1])
    assert goal.distance_left(10.0, here) == pytest.approx(90.0)
    middle = goal.legs[1]
    at = 0.5 * (middle.start_time + middle.end_time)
    p = goal.trajectory.sample(at).position
    assert goal.distance_left(at, p) == pytest.approx(15.0 + 30.0, abs=1e-6)


@pytest.mark.parametrize(("speed", "point", "word"), [
    (5.0, (60.0, 60.0, 30.0), "speed"),                # above max_speed 4
    (3.0, (140.0, 60.0, 30.0), "geofence"),            # quad 2's slot at x = 160
    (3.0, (0.0, 60.0, 61.0), "geofence"),              # above the ceiling
    (3.0, (0.0, 60.0, 2.0), "ground"),                 # offsets at z 0: slots at 2 m ok
])
def test_a_goal_breaking_a_limit_is_refused_with_the_reason(speed: float, point: tuple,
                                                            word: str) -> None:
    if word == "ground":  # a formation whose slots hang 3 m below its leader
        plan = replace(F1, agents=tuple(replace(a, offset=(a.offset[0], a.offset[1], -3.0))
                                        for a in F1.agents))
    else:
        plan = F1
    goal = path_goal(StationAction.GO_TO, plan, 0.0, np.array([0.0, 60.0, 30.0]), 0.0,
                     [point], speed)
    check = check_goal(goal, MISSION, _slots(plan), None)  # type: ignore[arg-type]
    assert not check.accepted and word in check.reason, check.reason


def test_a_goal_over_the_other_formation_too_close_in_height_is_refused() -> None:
    from qf_mission.separation import footprint
    theirs = footprint(np.array([0.0, 0.0, 12.0]), F2.offsets, MISSION.footprint_margin)
    goal = path_goal(StationAction.GO_TO, F1, 0.0, np.array([0.0, 60.0, 30.0]), 0.0,
                     [(0.0, 0.0, 15.0)], 3.0)
    check = check_goal(goal, MISSION, _slots(F1), lambda tau: (12.0, theirs))  # type: ignore
    assert not check.accepted and "altitude separation" in check.reason


class Station:
    """A goal runner over two commanders, fed like a station's core."""

    def __init__(self) -> None:
        self.commanders = {f.id: FormationCommander(f, MISSION.min_altitude_separation,
                                                    MISSION.footprint_margin)
                           for f in MISSION.formations}
        self.positions: dict[int, tuple[float, float, float]] = {}
        self.modes: dict[int, str] = {}
        self.commanding = [1, 2]
        self.runner = GoalRunner(MISSION, self.commanders, LIMITS, lambda: self.commanding,
                                 lambda f, now: None, self.positions, self.modes, 1)

    def fly(self, now: float, in_slots: bool = True) -> None:
        """One command period: the leader commanded, the members where their slots are."""
        c = self.commanders[1]
        if c.started:
            plan = c.command(now, None, None)
            for k, agent in enumerate(c.slots.members):
                slot = plan.position + c.slots.at(plan.mission_time)[k]
                self.positions[agent] = tuple(slot + (0.0 if in_slots else 3.0))


def test_a_takeoff_succeeds_once_the_leader_has_climbed_and_the_slots_are_taken() -> None:
    s = Station()
    token, check = s.runner.submit(1, GoalRequest(StationAction.TAKEOFF, height=30.0), 0.0)
    assert check.accepted
    for now in np.arange(0.0, 19.9, 0.5):
        s.fly(float(now))
        assert s.runner.progress(1, token, float(now)).outcome is None
    s.fly(20.5)
    done = s.runner.progress(1, token, 20.5)
    assert done.outcome == GoalOutcome.SUCCEEDED and done.formation_rms_error == 0.0
    assert done.leader_position[2] == pytest.approx(30.0)


def test_a_goal_on_the_ground_other_than_takeoff_is_refused() -> None:
    s = Station()
    token, check = s.runner.submit(1, GoalRequest(StationAction.GO_TO,
                                                  waypoints=((0.0, 60.0, 20.0),)), 0.0)
    assert not check.accepted and "take it off first" in check.reason
    ended = s.runner.progress(1, token, 0.0)
    assert ended.outcome == GoalOutcome.ABORTED and ended.message.startswith(REFUSED)


def test_a_new_goal_preempts_the_running_one_and_a_cancel_holds() -> None:
    s = Station()
    s.runner.submit(1, GoalRequest(StationAction.TAKEOFF, height=30.0), 0.0)
    s.fly(21.0)
    first, _ = s.runner.submit(1, GoalRequest(StationAction.GO_TO,
                                              waypoints=((60.0, 60.0, 30.0),)), 21.0)
    s.fly(25.0)
    second, check = s.runner.submit(1, GoalRequest(StationAction.GO_TO,
                                                   waypoints=((0.0, 90.0, 30.0),)), 25.0)
    assert check.accepted
    old = s.runner.progress(1, first, 25.0)
    assert old.outcome == GoalOutcome.ABORTED and old.message.startswith(PREEMPTED)
    s.fly(30.0)
    where = s.commanders[1].last.position.copy()  # type: ignore[union-attr]
    assert s.runner.cancel(1, second, 30.0).accepted
    assert s.runner.progress(1, second, 30.0).outcome == GoalOutcome.CANCELED
    s.fly(40.0)
    assert s.commanders[1].last.position == pytest.approx(where)  # type: ignore[union-attr]
    assert s.commanders[1].last.phase == Phase.HOLD  # type: ignore[union-attr]
    # the next goal flies on from the hold, the mission clock running again
    third, check = s.runner.submit(1, GoalRequest(StationAction.GO_TO,
                                                  waypoints=((0.0, 60.0, 30.0),)), 40.0)
    assert check.accepted and s.commanders[1].hold is None


def test_a_formation_far_from_its_slots_does_not_arrive_and_times_out() -> None:
    s = Station()
    token, _ = s.runner.submit(1, GoalRequest(StationAction.TAKEOFF, height=30.0), 0.0)
    for now in np.arange(0.0, 31.0, 0.5):
        s.fly(float(now), in_slots=False)
        progress = s.runner.progress(1, token, float(now))
        if now < 30.4:
            assert progress.outcome is None, now
    assert progress.outcome == GoalOutcome.ABORTED and "did not settle" in progress.message


def test_a_land_ends_when_every_member_reports_landed() -> None:
    s = Station()
    s.runner.submit(1, GoalRequest(StationAction.TAKEOFF, height=30.0), 0.0)
    s.fly(21.0)
    token, check = s.runner.submit(1, GoalRequest(StationAction.LAND), 21.0)
    assert check.accepted and s.commanders[1].hold.phase == Phase.LAND  # type: ignore
    s.modes.update({1: AgentMode.LANDED, 2: AgentMode.LANDED, 3: AgentMode.LANDING})
    assert s.runner.progress(1, token, 40.0).outcome is None
    s.modes[3] = AgentMode.LANDED
    assert s.runner.progress(1, token, 41.0).outcome == GoalOutcome.SUCCEEDED
    # landed: a takeoff climbs again from where it came down
    again, check = s.runner.submit(1, GoalRequest(StationAction.TAKEOFF, height=20.0), 42.0)
    assert check.accepted and s.commanders[1].hold is None


def test_a_goal_for_a_formation_not_commanded_here_is_refused() -> None:
    s = Station()
    s.commanding = [1]
    _, check = s.runner.submit(2, GoalRequest(StationAction.TAKEOFF, height=12.0), 0.0)
    assert not check.accepted and "not commanded by this station" in check.reason


def test_after_the_land_order_only_land_goals_are_taken() -> None:
    s = Station()
    ordered = [False]
    s.runner = GoalRunner(MISSION, s.commanders, LIMITS, lambda: s.commanding,
                          lambda f, now: None, s.positions, s.modes, 1, lambda: ordered[0])
    s.runner.submit(1, GoalRequest(StationAction.TAKEOFF, height=30.0), 0.0)
    ordered[0] = True
    _, check = s.runner.submit(1, GoalRequest(StationAction.GO_TO,
                                              waypoints=((0.0, 60.0, 20.0),)), 5.0)
    assert not check.accepted and "/qf/land_all" in check.reason
    assert s.runner.submit(1, GoalRequest(StationAction.LAND), 5.0)[1].accepted


def test_a_land_of_a_covered_formation_says_its_members_are_not_heard() -> None:
    s = Station()
    s.runner.submit(2, GoalRequest(StationAction.TAKEOFF, height=12.0), 0.0)
    token, check = s.runner.submit(2, GoalRequest(StationAction.LAND), 20.0)
    ended = s.runner.progress(2, token, 20.5)
    assert check.accepted and ended.outcome == GoalOutcome.SUCCEEDED
    assert ended.message.startswith("landing:") and "does not hear" in ended.message
