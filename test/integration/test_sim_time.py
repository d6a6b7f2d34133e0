"""The control loop runs on the node clock: with ``use_sim_time`` it follows /clock.

A plant and an agent share a private Context with a driver node that publishes
/clock in 2 ms steps (as fast as the executor goes, not in wall time) and a
still virtual leader. The agent's control timer must tick at ``control_rate``
in sim time and fly the plant to the slot.
"""

from __future__ import annotations

import time

import rclpy
from builtin_interfaces.msg import Time
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from qf_agent.agent_node import AgentNode
from qf_core.names import quad_topic
from qf_interfaces.msg import ControlInput, VirtualLeaderCommand
from qf_model import Z
from qf_plant_sim.plant_node import PlantNode
from qf_ros.qos import COMMAND_QOS, CONTROL_QOS

from .conftest import free_domain_id

SIM_STEP_NS = 2_000_000  # [ns] of sim time per /clock message
COMMAND_EVERY = 25  # clock steps between two uplink commands (20 Hz)
SIM_DURATION_NS = 5_000_000_000  # [ns] of sim time to fly
WALL_TIMEOUT = 90.0  # [s] on a loaded machine
LEADER_Z = 3.0  # [m]


def stamp(ns: int) -> Time:
    return Time(sec=ns // 10**9, nanosec=ns % 10**9)


def test_control_ticks_at_control_rate_in_sim_time_and_reaches_the_slot() -> None:
    context = Context()
    rclpy.init(context=context, domain_id=free_domain_id())
    executor = SingleThreadedExecutor(context=context)
    sim = [Parameter("use_sim_time", value=True), Parameter("formation", value=1),
           Parameter("agent", value=1)]
    try:
        plant = PlantNode(context=context, parameter_overrides=sim)
        # the driver sends unsigned commands: this test is about time, not signatures
        agent = AgentNode(context=context,
                          parameter_overrides=[*sim, Parameter("signing", value=False)])
        driver = rclpy.create_node("sim_driver", context=context)
        clock = driver.create_publisher(Clock, "/clock", 10)
        uplink = driver.create_publisher(VirtualLeaderCommand, quad_topic(1, 1, "uplink"),
                                         COMMAND_QOS)
        controls: list[ControlInput] = []
        driver.create_subscription(ControlInput, quad_topic(1, 1, "control"), controls.append,
                                   CONTROL_QOS)
        for node in (plant, agent, driver):
            executor.add_node(node)
        now_ns, step, deadline = 10**9, 0, time.monotonic() + WALL_TIMEOUT
        while now_ns < 10**9 + SIM_DURATION_NS and time.monotonic() < deadline:
            now_ns, step = now_ns + SIM_STEP_NS, step + 1
            clock.publish(Clock(clock=stamp(now_ns)))
            if step % COMMAND_EVERY == 0:
                msg = VirtualLeaderCommand(formation=1, station="sim_driver", seq=step,
                                           phase="join")
                msg.header.stamp = stamp(now_ns)
                msg.position.z = LEADER_Z
                uplink.publish(msg)
            for _ in range(3):
                executor.spin_once(timeout_sec=0.0)
        times = [c.header.stamp.sec + c.header.stamp.nanosec * 1e-9 for c in controls]
        assert len(times) > 100, f"{len(times)} controls by sim time {now_ns * 1e-9:.2f} s"
        rate = (len(times) - 1) / (times[-1] - times[0])
        assert abs(rate - agent.settings.control_rate) < 5.0, f"{rate:.1f} Hz in sim time"
        assert abs(float(plant.sim.state[Z]) - LEADER_Z) < 0.5  # [m]
    finally:
        executor.shutdown()
        for node in executor.get_nodes():
            node.destroy_node()
        rclpy.try_shutdown(context=context)
