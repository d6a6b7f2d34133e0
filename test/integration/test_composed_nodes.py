"""Node classes compose into one process: a plant and an agent on one executor.

No global state: both nodes live in a private rclpy Context, a third node
plays the ground station, and the agent flies its plant to the commanded slot.
This is how many quadcopters share a process when a fleet outgrows one
process per node.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from qf_agent.agent_node import AgentNode
from qf_core.names import quad_topic
from qf_core.signing import read_signer, sign_message, write_run_keys
from qf_interfaces.msg import AgentStatus, VirtualLeaderCommand
from qf_plant_sim.plant_node import PlantNode
from qf_ros.qos import COMMAND_QOS, STATUS_QOS

from .conftest import free_domain_id

SLOT_TOLERANCE = 0.2  # [m]
FLIGHT_TIMEOUT = 60.0  # [s] wall time for a 3 m climb on a loaded machine
OFFSET = (-10.0, 0.0, 0.0)  # [m] formation offset of the agent
LEADER = (0.0, 0.0, 3.0)  # [m] virtual leader held still


def test_plant_and_agent_in_one_process_reach_the_slot(tmp_path: Path) -> None:
    # the agent trusts its formation's station: the test signs as it, with its key
    keys = write_run_keys(tmp_path / "keys", ("formation1/ground_station", "quad1"))
    key = read_signer(keys.private("formation1/ground_station"))
    context = Context()
    rclpy.init(context=context, domain_id=free_domain_id())
    executor = SingleThreadedExecutor(context=context)
    common = [Parameter("formation", value=1), Parameter("agent", value=1)]
    try:
        plant = PlantNode(context=context, parameter_overrides=[
            *common, Parameter("initial_position", value=[-11.0, 1.0, 0.0])])
        agent = AgentNode(context=context, parameter_overrides=[
            *common, Parameter("formation_offset", value=list(OFFSET)),
            Parameter("key_file", value=str(keys.private("quad1"))),
            Parameter("public_keys", value=str(keys.public))])
        station = rclpy.create_node("test_station", context=context)
        uplink = station.create_publisher(VirtualLeaderCommand, quad_topic(1, 1, "uplink"),
                                          COMMAND_QOS)
        statuses: list[AgentStatus] = []
        station.create_subscription(AgentStatus, quad_topic(1, 1, "status"), statuses.append,
                                    STATUS_QOS)
        seq = 0

        def command() -> None:
            nonlocal seq
            seq += 1
            msg = VirtualLeaderCommand(formation=1, station="formation1/ground_station",
                                       seq=seq, phase="join", session=1)
            msg.header.stamp = station.get_clock().now().to_msg()
            msg.position.x, msg.position.y, msg.position.z = LEADER
            uplink.publish(sign_message(msg, key))

        station.create_timer(0.05, command)
        for node in (plant, agent, station):
            executor.add_node(node)

        def error(msg: AgentStatus) -> float:
            e = msg.formation_error
            return math.sqrt(e.x**2 + e.y**2 + e.z**2)

        deadline = time.monotonic() + FLIGHT_TIMEOUT
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            last = statuses[-1] if statuses else None
            if last is not None and last.mode == "tracking" and error(last) < SLOT_TOLERANCE:
                break
        assert statuses, "no status from the composed agent"
        last = statuses[-1]
        assert last.command_source == "ground_station" and last.mode == "tracking"
        assert error(last) < SLOT_TOLERANCE, f"{error(last):.2f} m from the slot"
        assert abs(last.position.z - LEADER[2]) < SLOT_TOLERANCE
    finally:
        executor.shutdown()
        for node in executor.get_nodes():
            node.destroy_node()
        rclpy.try_shutdown(context=context)
