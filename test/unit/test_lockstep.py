"""Lockstep sim time without a graph: the barrier, the inbox, the matching counts."""

from __future__ import annotations

from pathlib import Path

from qf_bringup import processes as proc
from qf_bringup.subscriptions import lockstep_table
from qf_lockstep.clock_side import (
    FIRST_WAIT,
    PACE_FACTOR,
    Barrier,
    participants,
)
from qf_lockstep.inbox import StepInbox
from qf_lockstep.protocol import STEP_PHASE, TICK_PHASE
from qf_mission import load_mission

ROOT = Path(__file__).resolve().parents[2]
NODES = {"/f1/q1/plant": "plant", "/f1/q1/agent": "agent", "/f1/ground_station": "ground_station"}


def test_barrier_waits_for_the_phase_kinds_only() -> None:
    barrier = Barrier(dict(NODES), timeout=2.0)
    barrier.begin(STEP_PHASE, 10, wall=0.0)
    assert barrier.complete(0.1) == (False, [])
    barrier.on_ack("/f1/q1/agent", 10)  # an agent does not end a plant phase
    assert barrier.complete(0.1) == (False, [])
    barrier.on_ack("/f1/q1/plant", 10)
    assert barrier.complete(0.1) == (True, [])
    barrier.begin(TICK_PHASE, 10, wall=0.2)
    assert barrier.waiting == {"/f1/q1/agent", "/f1/ground_station"}


def test_barrier_ignores_acknowledgements_of_another_step() -> None:
    barrier = Barrier(dict(NODES), timeout=2.0)
    barrier.begin(STEP_PHASE, 20, wall=0.0)
    barrier.on_ack("/f1/q1/plant", 10)
    assert barrier.complete(0.1) == (False, [])


def test_barrier_declares_a_silent_participant_dead_and_takes_it_back() -> None:
    barrier = Barrier(dict(NODES), timeout=2.0)
    barrier.begin(TICK_PHASE, 10, wall=0.0)
    barrier.on_ack("/f1/q1/agent", 10)
    assert barrier.complete(FIRST_WAIT - 1.0) == (False, [])
    assert barrier.complete(FIRST_WAIT + 0.5) == (True, ["/f1/ground_station"])
    barrier.begin(TICK_PHASE, 20, wall=FIRST_WAIT + 1.0)
    assert barrier.waiting == {"/f1/q1/agent"}  # not waited for while dead
    assert barrier.on_ack("/f1/ground_station", 0) is not None  # a restart announces itself
    barrier.begin(TICK_PHASE, 30, wall=FIRST_WAIT + 2.0)
    assert "/f1/ground_station" in barrier.waiting


def test_barrier_knows_when_everyone_announced() -> None:
    barrier = Barrier(dict(NODES), timeout=2.0)
    for name in NODES:
        assert not barrier.all_announced
        barrier.on_ack(name, 0)
    assert barrier.all_announced
    barrier.on_ack("/someone/else", 0)  # not a participant: ignored
    assert barrier.announced == set(NODES)


def test_inbox_releases_only_earlier_stamps_in_stamp_then_rank_order() -> None:
    inbox = StepInbox()
    seen: list[tuple[str, float]] = []

    def take(msg: str, stamp: float) -> None:
        seen.append((msg, stamp))

    inbox.hold(20_000_000, 1, take, "relay@20")
    inbox.hold(20_000_000, 0, take, "uplink@20")
    inbox.hold(10_000_000, 1, take, "relay@10")
    inbox.hold(30_000_000, 0, take, "uplink@30")
    assert inbox.release(20_000_000) == 1  # the tick's own stamp waits for the next tick
    assert inbox.release(30_000_000) == 2
    assert [m for m, _ in seen] == ["relay@10", "uplink@20", "relay@20"]
    assert seen[0][1] == 0.01  # the stamp is the arrival time
    assert len(inbox) == 1


def test_expected_subscribers_count_every_reader_of_a_quadcopter() -> None:
    mission_file = ROOT / "missions" / "test_formation1_short.yaml"
    mission = load_mission(mission_file)
    nodes = proc.mission_nodes(mission, mission_file, Path("/tmp/bag"), lockstep=True)
    quads = [(f.id, a.id) for f in mission.formations for a in f.agents]
    expected = lockstep_table([[n] for n in nodes], quads, mission.formation_ids)
    assert expected["/clock"] == len(nodes)
    assert expected["/lockstep/step"] == 3
    assert expected["/formation1/quad1/odom"] == 2
    # recorder, monitor, station and the two other agents of the formation
    assert expected["/formation1/quad1/status"] == 5
    assert expected["/formation1/quad1/relay"] == 3  # recorder, quad2, quad3
    assert set(participants(nodes).values()) == {"plant", "agent", "ground_station"}
    assert all(n.parameters["use_sim_time"] for n in nodes)
    assert all(n.parameters.get("lockstep") for n in nodes if n.kind != "recorder")


def test_barrier_declares_a_participant_whose_process_exited_dead_at_once() -> None:
    barrier = Barrier(dict(NODES), timeout=2.0)
    barrier.begin(TICK_PHASE, 10, wall=0.0)
    barrier.on_ack("/f1/q1/agent", 10)
    assert barrier.complete(0.1, exited={"/f1/ground_station"}) == (True, ["/f1/ground_station"])
    assert barrier.dead == {"/f1/ground_station"}


def test_barrier_waits_longer_for_a_live_participant_when_the_run_is_slow() -> None:
    barrier = Barrier(dict(NODES), timeout=2.0)
    assert barrier.wait == FIRST_WAIT  # no pace yet: the first step of a fleet is slow
    wall = 0.0
    for step in range(1, 11):  # a loaded machine: every phase takes 0.5 s of wall time
        barrier.begin(STEP_PHASE, step, wall=wall)
        barrier.on_ack("/f1/q1/plant", step)
        wall += 0.5
        assert barrier.complete(wall) == (True, [])
    assert barrier.wait == min(FIRST_WAIT, 0.5 * PACE_FACTOR)
    barrier.begin(STEP_PHASE, 11, wall=wall)
    assert barrier.complete(wall + 10.0) == (False, [])  # slow is not dead
    assert barrier.complete(wall + 0.5 * PACE_FACTOR) == (True, ["/f1/q1/plant"])
    barrier.pace.extend([FIRST_WAIT] * 50)  # a crawling run: a hang still ends
    assert barrier.wait == FIRST_WAIT
def test_barrier_awaits_restarted_participants_until_they_announce_again() -> None:
    barrier = Barrier(dict(NODES), timeout=2.0)
    for name in NODES:
        barrier.on_ack(name, 0)
    barrier.expect_rejoin(["/f1/q1/agent", "/recorder"])  # the recorder takes no part
    assert barrier.awaited() == ["/f1/q1/agent"] and not barrier.all_announced
    barrier.on_ack("/f1/q1/plant", 50)
    assert barrier.awaited() == ["/f1/q1/agent"]
    barrier.on_ack("/f1/q1/agent", 0)  # the new process announces itself
    assert barrier.awaited() == [] and barrier.all_announced
