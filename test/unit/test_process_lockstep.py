"""What the nodes of one composed process share: lockstep plumbing, timer phases.

``qf_lockstep.node_side.ProcessLockstep`` and ``qf_bringup.container.align_timers``.

Real rclpy nodes in a private ``Context`` on a private domain (:data:`DOMAIN_ID`,
outside the range ``run_mission.py`` picks from); the tests wait on conditions
with timeouts.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from qf_bringup import processes as proc
from qf_bringup.subscriptions import lockstep_table
from qf_mission import load_mission

ROOT = Path(__file__).resolve().parents[2]
DOMAIN_ID = 103
"""Private ROS domain of the test (run_mission.py picks 1-100)."""
TIMEOUT = 15.0
"""Longest wait for discovery or delivery [s]."""


def test_a_composed_process_subscribes_to_the_clock_and_the_steps_once() -> None:
    mission_file = ROOT / "missions" / "test_two_formations.yaml"
    mission = load_mission(mission_file)
    nodes = proc.mission_nodes(mission, mission_file, Path("/tmp/bag"), lockstep=True)
    groups = [p.nodes for p in proc.group_processes(nodes, "per-formation", 2)]
    quads = [(f.id, a.id) for f in mission.formations for a in f.agents]
    expected = lockstep_table(groups, quads, mission.formation_ids)
    # recorder, two stations, two containers of a formation's plants and agents
    assert len(groups) == 5
    assert expected["/clock"] == 5
    assert expected["/lockstep/step"] == 2
    alone = lockstep_table([[n] for n in nodes], quads, mission.formation_ids)
    assert alone["/clock"] == len(nodes)  # one process per node


@pytest.mark.parametrize(("layout", "one_phase"), [
    ("per-node", False), ("per-quadcopter", True), ("per-formation", True), ("pool", True)])
def test_a_run_has_one_phase_where_every_plant_shares_its_process_with_its_agent(
        layout: str, one_phase: bool) -> None:
    from qf_lockstep.clock_side import plants_step_on_clock

    mission_file = ROOT / "missions" / "test_two_formations.yaml"
    mission = load_mission(mission_file)
    nodes = proc.mission_nodes(mission, mission_file, Path("/tmp/bag"), lockstep=True)
    groups = [p.nodes for p in proc.group_processes(nodes, layout, 2)]
    assert plants_step_on_clock(groups) is one_phase
    quads = [(f.id, a.id) for f in mission.formations for a in f.agents]
    table = lockstep_table(groups, quads, mission.formation_ids, one_phase)
    assert ("/lockstep/step" in table) is not one_phase  # nobody subscribes to the steps
    # one plant away from its agent (a process of its own) makes the whole run two-phase
    plant = next(n for n in nodes if n.kind.value == "plant")
    split = [[n for n in g if n is not plant] for g in groups] + [[plant]]
    assert not plants_step_on_clock([g for g in split if g])


@pytest.fixture
def graph() -> Iterator[dict[str, Any]]:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    executor = SingleThreadedExecutor(context=context)
    made: list[Any] = []
    try:
        yield {"context": context, "executor": executor, "nodes": made}
    finally:
        for node in made:
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)


def node(graph: dict[str, Any], name: str, sim_time: bool = True, **kwargs: Any) -> Any:
    from rclpy.parameter import Parameter

    from qf_lockstep.node_clock import HostClockNode

    made = HostClockNode(name, context=graph["context"],
                         parameter_overrides=[Parameter("use_sim_time", value=sim_time)],
                         **kwargs)
    graph["nodes"].append(made)
    return made


def spin_until(executor: Any, done: Callable[[], bool]) -> None:
    deadline = time.monotonic() + TIMEOUT
    while not done():
        assert time.monotonic() < deadline, "timed out"
        executor.spin_once(timeout_sec=0.05)


def clock_subscriptions(n: Any) -> int:
    return sum(s.topic_name == "/clock" for s in n.subscriptions)


def test_one_clock_subscription_drives_every_node_of_the_process(graph: dict[str, Any]) -> None:
    from rosgraph_msgs.msg import Clock

    from qf_core.stamps import time_of
    from qf_lockstep.node_side import LOCKSTEP_QOS, ProcessLockstep

    shared = ProcessLockstep()
    first, second = (node(graph, n, process_lockstep=shared) for n in ("first", "second"))
    alone = node(graph, "alone")
    assert (clock_subscriptions(first), clock_subscriptions(second)) == (1, 0)
    assert clock_subscriptions(alone) == 1 and second.get_parameter("use_sim_time").value
    clock = node(graph, "clock", sim_time=False)
    pub = clock.create_publisher(Clock, "/clock", LOCKSTEP_QOS)
    for n in graph["nodes"]:
        graph["executor"].add_node(n)
    spin_until(graph["executor"], lambda: pub.get_subscription_count() == 2)
    stamp = 1_230_000_000

    def arrived() -> bool:
        pub.publish(Clock(clock=time_of(stamp)))
        return all(n.get_clock().now().nanoseconds == stamp for n in (first, second, alone))

    spin_until(graph["executor"], arrived)


def test_a_phase_is_acknowledged_once_when_every_member_is_done(graph: dict[str, Any]) -> None:
    from qf_core.stamps import time_of
    from qf_interfaces.msg import LockstepAck
    from qf_lockstep.node_side import LOCKSTEP_QOS, LockstepParticipant, ProcessLockstep
    from qf_lockstep.protocol import ACK_TOPIC, STEP_PHASE

    shared = ProcessLockstep()
    plants = [LockstepParticipant(node(graph, f"plant{i}", process_lockstep=shared), [],
                                  phase=STEP_PHASE) for i in (1, 2)]
    agent = LockstepParticipant(node(graph, "agent", process_lockstep=shared), [])
    heard: list[LockstepAck] = []
    clock = node(graph, "clock", sim_time=False)
    sub = clock.create_subscription(LockstepAck, ACK_TOPIC, heard.append, LOCKSTEP_QOS)
    for n in graph["nodes"]:
        graph["executor"].add_node(n)
    # one publisher per participant for its announcements, one for the process
    spin_until(graph["executor"], lambda: sub.get_publisher_count() == 4)
    step = time_of(10_000_000)
    plants[0].ack(step)
    agent.ack(step)  # the tick phase has one member: done at once
    plants[1].ack(step)  # the last plant sends for both
    spin_until(graph["executor"], lambda: sum(m.stamp == step for m in heard) == 2)
    acks = sorted((m.node, list(m.nodes)) for m in heard if m.stamp == step)
    assert acks == [("/agent", []), ("/plant1", ["/plant2"])]


def test_each_plant_takes_its_waiting_control_before_the_step(graph: dict[str, Any]) -> None:
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    from qf_lockstep.node_side import LOCKSTEP_QOS, ProcessLockstep
    from qf_lockstep.protocol import STEP_TOPIC

    shared = ProcessLockstep()
    seen: list[str] = []
    plants = [node(graph, f"plant{i}", process_lockstep=shared) for i in (1, 2)]
    for i, plant in enumerate(plants, start=1):
        control = plant.create_subscription(String, f"/control{i}",
                                            lambda m: seen.append(m.data), LOCKSTEP_QOS)
        shared.subscribe_steps(plant, lambda m, i=i: seen.append(f"step{i}"), [control])
    talker = node(graph, "talker", sim_time=False)
    controls = [talker.create_publisher(String, f"/control{i}", LOCKSTEP_QOS) for i in (1, 2)]
    step = talker.create_publisher(Clock, STEP_TOPIC, LOCKSTEP_QOS)
    spin_until(graph["executor"], lambda: all(
        p.get_subscription_count() == 1 for p in (*controls, step)))
    for i, pub in enumerate(controls, start=1):
        pub.publish(String(data=f"control{i}"))
    time.sleep(0.2)  # delivered to the readers' queues, not taken: nothing spins yet
    step.publish(Clock())
    # only the node that hosts the step subscription spins: the second plant's control
    # is taken by the step itself, before its handler
    graph["executor"].add_node(plants[0])
    spin_until(graph["executor"], lambda: "step2" in seen)
    assert seen == ["control1", "step1", "control2", "step2"]


def test_with_one_phase_the_plants_step_on_the_clock_before_the_tick_runs(
        graph: dict[str, Any]) -> None:
    from rosgraph_msgs.msg import Clock

    from qf_core.stamps import nanoseconds, time_of
    from qf_interfaces.msg import LockstepAck
    from qf_lockstep.node_side import LOCKSTEP_QOS, LockstepParticipant, ProcessLockstep
    from qf_lockstep.protocol import ACK_TOPIC, STEP, STEP_PHASE

    shared = ProcessLockstep(plants_step_on_clock=True)
    plant, agent = (node(graph, n, process_lockstep=shared) for n in ("plant", "agent"))
    seen: list[tuple[str, int, int]] = []  # (what, its stamp, the node's clock then)
    plant_part = LockstepParticipant(plant, [], phase=STEP_PHASE)
    agent_part = LockstepParticipant(agent, [])

    def step(msg: Clock) -> None:
        stamp = nanoseconds(msg.clock)
        seen.append(("step", stamp, plant.get_clock().now().nanoseconds))
        plant_part.ack(msg.clock)

    def tick() -> None:
        now = agent.get_clock().now()
        seen.append(("tick", now.nanoseconds, now.nanoseconds))
        agent_part.ack(now.to_msg())

    shared.subscribe_steps(plant, step, [])
    agent.create_timer(STEP, tick)
    assert not any(s.topic_name == "/lockstep/step" for n in (plant, agent)
                   for s in n.subscriptions)  # the step comes with /clock
    clock = node(graph, "clock", sim_time=False)
    heard: list[LockstepAck] = []
    acks = clock.create_subscription(LockstepAck, ACK_TOPIC, heard.append, LOCKSTEP_QOS)
    pub = clock.create_publisher(Clock, "/clock", LOCKSTEP_QOS)
    for n in graph["nodes"]:
        graph["executor"].add_node(n)
    spin_until(graph["executor"], lambda: pub.get_subscription_count() == 1
               and acks.get_publisher_count() == 3)
    for k in (1, 2):
        pub.publish(Clock(clock=time_of(k * 10_000_000)))
        spin_until(graph["executor"], lambda k=k: any(
            nanoseconds(m.stamp) == k * 10_000_000 for m in heard))
    # each step reaches the plant while the process's clock still shows the step before
    assert seen == [("step", 10_000_000, 0), ("tick", 10_000_000, 10_000_000),
                    ("step", 20_000_000, 10_000_000), ("tick", 20_000_000, 20_000_000)]
    # one acknowledgement per step, for the plant and the agent together
    assert [(nanoseconds(m.stamp), m.node, list(m.nodes)) for m in heard] == [
        (10_000_000, "/plant", ["/agent"]), (20_000_000, "/plant", ["/agent"])]


def test_a_containers_timers_are_put_in_phase(graph: dict[str, Any]) -> None:
    from qf_bringup.container import align_timers

    first = node(graph, "early", sim_time=False)
    early = first.create_timer(1.0, lambda: None)
    time.sleep(0.3)  # the second node is built 0.3 s later
    late = node(graph, "late", sim_time=False).create_timer(1.0, lambda: None)
    cancelled = first.create_timer(1.0, lambda: None)
    cancelled.cancel()

    def gap() -> float:
        return abs(early.time_until_next_call() - late.time_until_next_call()) * 1e-9

    assert gap() > 0.25
    align_timers(graph["nodes"])
    assert gap() < 0.1  # [s] the restarts are microseconds apart; 0.1 s for a loaded machine
    assert cancelled.is_canceled()  # a cancelled timer stays cancelled


def test_a_participant_announces_only_once_its_publishers_have_the_tables_subscribers(
        graph: dict[str, Any]) -> None:
    from std_msgs.msg import Empty

    from qf_interfaces.msg import LockstepAck, LockstepSubscribers
    from qf_lockstep.node_side import (
        ANNOUNCE_PERIOD,
        LOCKSTEP_QOS,
        SUBSCRIBERS_QOS,
        LockstepParticipant,
    )
    from qf_lockstep.protocol import ACK_TOPIC, SUBSCRIBERS_TOPIC

    talker = node(graph, "talker")
    talker.create_publisher(Empty, "/talk", 10)
    participant = LockstepParticipant(talker, [])
    clock = node(graph, "clock", sim_time=False)
    heard: list[LockstepAck] = []
    clock.create_subscription(LockstepAck, ACK_TOPIC, heard.append, LOCKSTEP_QOS)
    table = clock.create_publisher(LockstepSubscribers, SUBSCRIBERS_TOPIC, SUBSCRIBERS_QOS)
    for n in graph["nodes"]:
        graph["executor"].add_node(n)
    spin_until(graph["executor"], lambda: table.get_subscription_count() == 1)
    assert participant.unmatched() == [f"{SUBSCRIBERS_TOPIC} (no table yet)"]
    table.publish(LockstepSubscribers(topics=["/talk", "/other"], counts=[2, 5]))
    spin_until(graph["executor"], lambda: "(no table yet)" not in str(participant.unmatched()))
    assert participant.unmatched() == ["/talk (0 of 2 subscriptions)"]
    listeners = [node(graph, f"listener{i}", sim_time=False) for i in (1, 2)]
    listeners[0].create_subscription(Empty, "/talk", lambda _: None, 10)
    graph["executor"].add_node(listeners[0])
    spin_until(graph["executor"], lambda: participant.unmatched() == [
        "/talk (1 of 2 subscriptions)"])
    until = time.monotonic() + 3 * ANNOUNCE_PERIOD  # a few announcement periods pass
    spin_until(graph["executor"], lambda: time.monotonic() > until)
    assert not heard  # announcements wait for the second subscriber
    listeners[1].create_subscription(Empty, "/talk", lambda _: None, 10)
    graph["executor"].add_node(listeners[1])
    spin_until(graph["executor"], lambda: any(m.node == "/talker" for m in heard))
    assert participant.unmatched() == []
