"""Bad values on the input topics of a flying formation are refused, counted, survived.

While ``test_formation1_short.yaml`` flies in lockstep, a node of this test on the
run's domain publishes what a broken or hostile process could:

* on quad1's ``control`` (plant input): NaN, infinite, absurd thrust and torques, and
  a control addressed to quad2's body frame;
* on quad1's ``odom`` (agent input): a NaN state and an absurd position;
* on quad2's ``status`` (watched by quad1 and by the station): another formation,
  a quadcopter quad1 does not watch, an infinite position;
* on quad2's ``relay`` and quad1's ``uplink``: unsigned commands with NaN positions.

quad1 must count every refusal on its status (``refused_inputs``, ``refused_unsigned``),
its plant must log each refused control with its count, the station must log the
refused statuses, no process may crash, and every quadcopter must end on its slot.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from nav_msgs.msg import Odometry

from qf_interfaces.msg import AgentStatus, CommandRelay, ControlInput, VirtualLeaderCommand
from qf_ros.qos import COMMAND_QOS, CONTROL_QOS, RELIABLE_ODOMETRY_QOS, STATUS_QOS

from .conftest import BEHAVIOUR_RUN, ROOT, bag_folder, finish, free_domain_id, long_test
from .domain_node import DomainNode
from .flight_data import norm, run

pytestmark = long_test

Q1 = "/formation1/quad1"
Q2 = "/formation1/quad2"
STARTUP_TIMEOUT = 300.0  # [s; wall] until quad1 tracks on its uplink (a loaded machine)
CONDITION_TIMEOUT = 60.0  # [s; wall] for each awaited count
SIM_GAP = 1.2  # [s; sim] between two bad controls: the plant logs once a second
RUN_TIMEOUT = 600.0  # [s; wall]
SETTLE = 20.0  # [s; sim] of hover after the plan: room for the injections on a fast run
SLOT_TOLERANCE = 1.0  # [m]
PLANT_LOG_THROTTLE = 1.0  # [s; wall] throttle of the plant's refusal log line
BAD_CONTROLS = [  # (thrust, tau_yaw, tau_pitch, tau_roll), frame_id, word of the reason
    ((math.nan, 0.0, 0.0, 0.0), "quad1/base_link", "not finite"),
    ((0.0, math.inf, 0.0, 0.0), "quad1/base_link", "not finite"),
    ((1e12, 0.0, 0.0, 0.0), "quad1/base_link", "thrust"),
    ((0.0, 0.0, -1e9, 0.0), "quad1/base_link", "torques"),
    ((30.0, 0.0, 0.0, 0.0), "quad2/base_link", "addressed to"),
]


def bad_status(agent: int, formation: int, position: tuple[float, float, float]) -> AgentStatus:
    msg = AgentStatus(agent=agent, formation=formation, scheme="servo", mode="tracking",
                      command_source="ground_station")
    msg.position.x, msg.position.y, msg.position.z = position
    return msg


def bad_odometry(x: float, z: float) -> Odometry:
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = "world", "quad1/base_link"
    msg.pose.pose.position.x, msg.pose.pose.position.z = x, z
    msg.pose.pose.orientation.w = 1.0
    return msg


def nan_command() -> VirtualLeaderCommand:
    msg = VirtualLeaderCommand(formation=1, station="formation1/ground_station", seq=2**62,
                               phase="track")
    msg.position.x = msg.position.y = msg.position.z = math.nan
    return msg


class Injector(DomainNode):
    """A node on the run's domain that publishes bad messages and watches quad1's status."""

    def __init__(self, domain: int) -> None:
        super().__init__("injector", domain, f"{Q1}/status")
        pub = self.node.create_publisher
        self.control = pub(ControlInput, f"{Q1}/control", CONTROL_QOS)
        self.odom = pub(Odometry, f"{Q1}/odom", RELIABLE_ODOMETRY_QOS)
        self.neighbour = pub(AgentStatus, f"{Q2}/status", STATUS_QOS)
        self.relay = pub(CommandRelay, f"{Q2}/relay", COMMAND_QOS)
        self.uplink = pub(VirtualLeaderCommand, f"{Q1}/uplink", COMMAND_QOS)

    def sim_now(self) -> float:
        return 0.0 if self.status is None else self.status.header.stamp.sec + \
            self.status.header.stamp.nanosec * 1e-9

    def until_counted(self, field: str, send: Callable[[], None]) -> None:
        """Publish until quad1's status counts one more refusal in ``field``."""
        before = getattr(self.status, field)
        deadline = time.monotonic() + CONDITION_TIMEOUT
        while getattr(self.status, field) <= before:
            assert time.monotonic() < deadline, f"quad1 never counted {field}: {self.status}"
            send()
            end = time.monotonic() + 1.0
            while time.monotonic() < end and getattr(self.status, field) <= before:
                self.executor.spin_once(timeout_sec=0.05)


def test_bad_values_on_every_input_are_refused_counted_and_survived(tmp_path: Path) -> None:
    tmp_path = bag_folder("bad_inputs", tmp_path)
    domain = free_domain_id()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    flight = subprocess.Popen(
        [sys.executable, str(ROOT / "tools" / "run_mission.py"), "--mission",
         str(ROOT / "missions" / "test_formation1_short.yaml"), "--bag-dir", str(tmp_path),
         "--quiet", "--settle", str(SETTLE), *BEHAVIOUR_RUN], stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    injector = Injector(domain)
    try:
        injector.wait_for(lambda: injector.status is not None
                          and injector.status.command_source == "ground_station",
                          "quad1 on its uplink", STARTUP_TIMEOUT)
        agent_inputs: list[Callable[[], None]] = [
            lambda: injector.odom.publish(bad_odometry(math.nan, 10.0)),
            lambda: injector.odom.publish(bad_odometry(1e9, 10.0)),
            lambda: injector.neighbour.publish(bad_status(2, 2, (0.0, 0.0, 10.0))),
            lambda: injector.neighbour.publish(bad_status(7, 1, (0.0, 0.0, 10.0))),
            lambda: injector.neighbour.publish(bad_status(2, 1, (math.inf, 0.0, 10.0))),
        ]
        for send in agent_inputs:
            injector.until_counted("refused_inputs", send)
        relay = CommandRelay(relayed_by=2, command=nan_command())
        injector.until_counted("refused_unsigned", lambda: injector.relay.publish(relay))
        injector.until_counted("refused_unsigned",
                               lambda: injector.uplink.publish(nan_command()))
        for (thrust, yaw, pitch, roll), frame, _ in BAD_CONTROLS:
            msg = ControlInput(thrust=thrust, tau_yaw=yaw, tau_pitch=pitch, tau_roll=roll)
            msg.header.frame_id = frame
            injector.control.publish(msg)
            after = injector.sim_now() + SIM_GAP
            injector.wait_for(lambda after=after: injector.sim_now() > after, "sim time",
                              CONDITION_TIMEOUT)
            # the plant logs refusals throttled to one a second of wall time (rclpy's
            # throttle clock): space them so every one is logged, however fast sim time runs
            time.sleep(PLANT_LOG_THROTTLE + 0.2)
        status = injector.status
        assert status is not None
        print(f"quad1 refused {status.refused_inputs} inputs and {status.refused_unsigned} "
              "unsigned commands")
        assert status.refused_inputs >= len(agent_inputs) and status.refused_unsigned >= 2
        assert status.command_source == "ground_station"
    finally:
        injector.close()
        stdout, stderr = finish(flight, RUN_TIMEOUT)
    assert flight.returncode == 0, f"stdout:\n{stdout}\nstderr:\n{stderr}"
    bag = sorted(p for p in tmp_path.iterdir() if (p / "metadata.yaml").is_file())[-1]
    data = run(bag)
    for agent, quad in data.quads.items():
        assert norm(quad.status.formation_error[-1]) < SLOT_TOLERANCE, f"quad{agent}"
    logs = tmp_path / f".{bag.name}.logs"
    plant_log = "".join(p.read_text() for p in logs.glob("*.log")
                        if "plant" in p.name or "container" in p.name)
    refused = re.findall(r"quad1: refused control \((\d+) so far\): (.*)", plant_log)
    print(f"quad1's plant refused {len(refused)} controls: {[r for _, r in refused]}")
    assert [int(n) for n, _ in refused] == list(range(1, len(BAD_CONTROLS) + 1))
    for (_, reason), (_, _, word) in zip(refused, BAD_CONTROLS):
        assert word in reason
    station_log = "".join(p.read_text() for p in logs.glob("*ground_station*.log"))
    assert "refused agent status: status naming quad" in station_log
