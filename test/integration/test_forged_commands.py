"""Forged and replayed uplink commands against a flying formation (docs/security.md).

While ``test_formation1_short.yaml`` flies, a node of this test on the run's
domain publishes on ``/formation1/quad1/uplink`` what any process there can:
commands naming the real station with a huge ``seq``, a current stamp and a far
away position, unsigned or with a wrong signature, and replays of real commands
it captured (one just heard, one several seconds old). quad1 must refuse them
all, count them per reason on its status, stay on the ground-station source and
on its slot, and the run must end with every quadcopter within tolerance.
"""

from __future__ import annotations

import os
import re
import secrets
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from qf_bag.reader import read_messages
from qf_common.qos import COMMAND_QOS
from qf_interfaces.msg import AgentStatus, VirtualLeaderCommand

from .conftest import ROOT, finish, free_domain_id
from .domain_node import DomainNode
from .flight_data import norm, run

UPLINK, STATUS = "/formation1/quad1/uplink", "/formation1/quad1/status"
STARTUP_TIMEOUT = 150.0  # [s] until quad1 tracks on its uplink
CONDITION_TIMEOUT = 30.0  # [s] for each awaited condition
ATTEMPT_TIMEOUT = 1.0  # [s] before a forgery not yet counted is published again
RUN_TIMEOUT = 300.0  # [s] for the whole run
FORGED_POINT = (200.0, -150.0, 60.0)  # [m; world] where a forger would send quad1
FORGED_SEQ = 2**62  # far above any seq of the station
FORGED_EACH = 3  # forged messages of each kind
REPLAY_AGE = 4.0  # [s] age of the old captured command: beyond the 2 s window
SLOT_TOLERANCE = 1.0  # [m] run_mission's default --tolerance


class Attacker(DomainNode):
    """A node on the run's domain: listens to quad1's uplink and status, publishes forgeries."""

    def __init__(self, domain: int) -> None:
        super().__init__("forger", domain, STATUS)
        self.captured: list[tuple[float, VirtualLeaderCommand]] = []
        self.node.create_subscription(VirtualLeaderCommand, UPLINK, self._on_command,
                                      COMMAND_QOS)
        self.publisher = self.node.create_publisher(VirtualLeaderCommand, UPLINK, COMMAND_QOS)

    def _on_command(self, msg: VirtualLeaderCommand) -> None:
        if msg.seq < FORGED_SEQ:  # a real one, not our own forgery
            self.captured.append((time.monotonic(), msg))

    def until_counted(self, reason: int, make: Callable[[], VirtualLeaderCommand]) -> None:
        """Publish ``make()`` until quad1 counts one more refusal of ``reason`` (an index of
        :func:`_counts`): a starved agent's reader keeps only the newest commands of its
        depth, so a sample may be displaced before the agent takes it."""
        before = _counts(self.status)[reason]
        deadline = time.monotonic() + CONDITION_TIMEOUT
        while _counts(self.status)[reason] <= before:
            if time.monotonic() > deadline:
                raise AssertionError(f"quad1 never counted refusal {reason}: {self.status}")
            self.publisher.publish(make())
            self.wait_for(lambda: _counts(self.status)[reason] > before, "a count",
                          ATTEMPT_TIMEOUT, fail=False)

    def forge(self, signature: bytes) -> VirtualLeaderCommand:
        real = self.captured[-1][1]
        msg = VirtualLeaderCommand()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = "world"
        msg.formation, msg.station, msg.phase = real.formation, real.station, real.phase
        msg.seq, msg.session, msg.mission_time = FORGED_SEQ, real.session, real.mission_time
        msg.position.x, msg.position.y, msg.position.z = FORGED_POINT
        msg.signature = list(signature)
        return msg


def _counts(status: AgentStatus | None) -> tuple[int, int, int, int]:
    if status is None:
        return (0, 0, 0, 0)
    return (status.refused_unsigned, status.refused_bad_signature, status.refused_replayed,
            status.refused_out_of_window)


def test_forged_and_replayed_commands_are_refused_and_counted(tmp_path: Path) -> None:
    domain = free_domain_id()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    flight = subprocess.Popen(
        [sys.executable, str(ROOT / "tools" / "run_mission.py"), "--mission",
         str(ROOT / "missions" / "test_formation1_short.yaml"), "--bag-dir", str(tmp_path),
         "--quiet", "--clock", "wall"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, env=env, cwd=ROOT)
    attacker = Attacker(domain)
    try:
        attacker.wait_for(lambda: attacker.status is not None
                          and attacker.status.command_source == "ground_station"
                          and len(attacker.captured) > 0
                          and time.monotonic() - attacker.captured[0][0] > REPLAY_AGE + 1.0,
                          "quad1 on its uplink", STARTUP_TIMEOUT)
        old = next(m for t, m in reversed(attacker.captured)
                   if time.monotonic() - t > REPLAY_AGE)
        latest = attacker.captured[-1][1]
        attacks: list[tuple[int, Callable[[], VirtualLeaderCommand]]] = [
            (0, lambda: attacker.forge(bytes(32))),  # unsigned
            (1, lambda: attacker.forge(secrets.token_bytes(32))),  # wrongly signed
            (2, lambda: latest),  # a replay of a command quad1 has seen
            (3, lambda: old)]  # a replay from before the window
        for reason, make in attacks:
            for _ in range(FORGED_EACH):
                attacker.until_counted(reason, make)
        counts = _counts(attacker.status)
        print(f"quad1 refused (unsigned, bad signature, replayed, out of window): {counts}")
        assert all(c >= FORGED_EACH for c in counts)
        assert attacker.status is not None and attacker.status.command_source == "ground_station"
    finally:
        attacker.close()
        stdout, stderr = finish(flight, RUN_TIMEOUT)
    assert flight.returncode == 0, f"stdout:\n{stdout}\nstderr:\n{stderr}"
    (bag,) = [p for p in tmp_path.iterdir() if (p / "metadata.yaml").is_file()]
    quad = run(bag).quads[1]
    status = quad.status
    on_uplink = np.flatnonzero(status.source == "ground_station")
    # once on its uplink quad1 never left it, and never was commanded near the forged point
    assert set(status.source[on_uplink[0]:]) == {"ground_station"}
    assert norm(status.commanded - np.array(FORGED_POINT)).min() > 100.0
    assert norm(status.formation_error[-1]) < SLOT_TOLERANCE
    print(f"quad1 final formation error {norm(status.formation_error[-1]):.3f} m, "
          f"closest commanded slot to the forged point "
          f"{norm(status.commanded - np.array(FORGED_POINT)).min():.1f} m")
    # the refusals are in the bag too, on quad1's last status, and in its log
    last = list(read_messages(bag, [STATUS]))[-1].message
    assert _counts(last) >= counts
    # the agent's own log (per-node) or its process's (a composed layout)
    log = "".join(p.read_text() for p in tmp_path.glob(".*.logs/*.log")
                  if "quad1_agent" in p.name or p.name.startswith("container"))
    assert re.search(r"refused \d+ unsigned command\(s\) on the uplink claiming to be from "
                     "'formation1/ground_station'", log)
