"""The chaos schedule: seeded, valid as mission-file faults, never piling up on a formation."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from qf_bench.chaos import KINDS, ChaosSettings, chaos_mission, chaos_schedule
from qf_mission import load_mission, parse_mission

ROOT = Path(__file__).resolve().parents[2]
FILE = ROOT / "missions" / "test_two_formations.yaml"
MISSION = load_mission(FILE)
DATA = yaml.safe_load(FILE.read_text())
SEEDS = range(40)


def outage_of(fault: dict[str, object]) -> float:
    return float(fault.get("duration", fault.get("restart_after", 0.0)))  # type: ignore[arg-type]


def hit_formations(fault: dict[str, object]) -> set[int]:
    if fault["kind"] == "kill" and fault["target"] in ("station", "recorder"):
        return {1, 2}
    agent = fault.get("agent", fault.get("to"))
    return {MISSION.formation_of(int(agent)).id}  # type: ignore[arg-type]


def test_one_seed_gives_one_schedule_and_seeds_differ() -> None:
    first, again = chaos_schedule(MISSION, 7), chaos_schedule(MISSION, 7)
    assert first == again and first.describe() == again.describe()
    assert len({chaos_schedule(MISSION, seed).describe() for seed in SEEDS}) == len(SEEDS)


@pytest.mark.parametrize("seed", SEEDS)
def test_every_schedule_is_a_valid_mission_file(seed: int) -> None:
    data = chaos_mission(DATA, chaos_schedule(MISSION, seed))
    mission = parse_mission(data, source=f"chaos seed {seed}")  # raises on a bad fault
    assert mission.name == f"test_two_formations_chaos{seed}"
    assert DATA["mission"]["name"] == "test_two_formations"  # the input is left alone


def test_faults_never_overlap_on_a_formation_and_end_before_the_quiet_tail() -> None:
    settings = ChaosSettings()
    kinds_seen: set[str] = set()
    for seed in SEEDS:
        schedule = chaos_schedule(MISSION, seed, settings)
        busy: dict[int, float] = {}
        for fault in schedule.faults:
            at, outage = float(fault["at"]), outage_of(fault)
            assert at >= settings.start
            assert settings.outage[0] <= outage <= settings.outage[1]
            assert at + outage <= MISSION.duration - settings.quiet_tail
            for formation in hit_formations(fault):
                assert busy.get(formation, 0.0) <= at, f"seed {seed}: {fault} piles up"
                busy[formation] = at + outage
            kinds_seen.add(f"{fault['kind']}_{fault.get('target', '')}".rstrip("_"))
            assert not (fault["kind"] == "kill" and fault["target"] == "plant")
        for forgery in schedule.forgeries:
            assert forgery.agent in {a for f in MISSION.formations for a in f.agent_ids}
        kinds_seen |= {"forge"} if schedule.forgeries else set()
    assert kinds_seen == set(KINDS), kinds_seen  # every kind is drawn over the seeds


def test_the_kinds_can_be_narrowed_and_bad_settings_are_refused() -> None:
    only = chaos_schedule(MISSION, 3, ChaosSettings(kinds=("cut_uplink",)))
    assert only.faults and {f["kind"] for f in only.faults} == {"cut_uplink"}
    assert not only.forgeries
    with pytest.raises(ValueError, match="kinds"):
        ChaosSettings(kinds=("meteor",))
    with pytest.raises(ValueError, match="outage"):
        ChaosSettings(outage=(3.0, 1.0))
    with pytest.raises(ValueError, match="too short"):
        chaos_schedule(MISSION, 1, ChaosSettings(start=40.0))
