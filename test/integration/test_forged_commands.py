"""Forged and replayed uplink commands against a flying formation (docs/security.md).

While ``test_formation1_short.yaml`` flies, a node of this test on the run's
domain publishes on ``/formation1/quad1/uplink`` what any process there can:
commands naming the real station with a huge ``seq``, a current stamp and a far
away position, unsigned or with a wrong signature, and replays of real commands
it captured (one just heard, one several seconds old). Then it captures quad2:
holding quad2's private key (read from the run's key folder) it signs commands
naming the station, and relays on quad2's relay topic, as quad2 carrying such a
command and as quad3, another relayer, carrying a real one. quad1 must refuse them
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

from qf_agent.conversions import relay_message
from qf_bag.reader import read_messages
from qf_core.signing import SIGNATURE_BYTES, Signer, read_signer, sign_message
from qf_interfaces.msg import AgentStatus, CommandRelay, VirtualLeaderCommand
from qf_ros.qos import COMMAND_QOS

from .conftest import ROOT, finish, free_domain_id
from .domain_node import DomainNode
from .flight_data import norm, run

UPLINK, STATUS = "/formation1/quad1/uplink", "/formation1/quad1/status"
CAPTURED_RELAY = "/formation1/quad2/relay"  # quad1 takes relays from quad2 and quad3
BAD_SIGNATURE = 1  # the index of refused_bad_signature in _counts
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
        self.relay_publisher = self.node.create_publisher(CommandRelay, CAPTURED_RELAY,
                                                          COMMAND_QOS)

    def _on_command(self, msg: VirtualLeaderCommand) -> None:
        if msg.seq < FORGED_SEQ:  # a real one, not our own forgery
            self.captured.append((time.monotonic(), msg))

    def until_counted(self, reason: int,
                      make: Callable[[], VirtualLeaderCommand | CommandRelay]) -> None:
        """Publish ``make()`` (on the uplink, or a relay on quad2's relay topic) until quad1
        counts one more refusal of ``reason`` (an index of :func:`_counts`): a starved
        agent's reader keeps only the newest commands of its depth, so a sample may be
        displaced before the agent takes it."""
        before = _counts(self.status)[reason]
        deadline = time.monotonic() + CONDITION_TIMEOUT
        while _counts(self.status)[reason] <= before:
            if time.monotonic() > deadline:
                raise AssertionError(f"quad1 never counted refusal {reason}: {self.status}")
            msg = make()
            if isinstance(msg, CommandRelay):
                self.relay_publisher.publish(msg)
            else:
                self.publisher.publish(msg)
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

    def relay(self, command: VirtualLeaderCommand, relayed_by: int,
              key: Signer) -> CommandRelay:
        """A relay of ``command`` naming ``relayed_by``, signed with ``key``, from beside
        quad1 (the signatures are checked before the δ test)."""
        return relay_message(command, relayed_by, np.array([-10.0, 5.0, 10.0]),
                             self.node.get_clock().now().to_msg(), key)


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
        attacks: list[tuple[int, Callable[[], VirtualLeaderCommand]]] = [
            (0, lambda: attacker.forge(bytes(SIGNATURE_BYTES))),  # unsigned
            (1, lambda: attacker.forge(secrets.token_bytes(SIGNATURE_BYTES))),  # wrongly signed
            # a replay of the newest real command: quad1 refuses whichever copy comes second
            # (a fixed capture ages out of the window while a loaded machine counts the rest)
            (2, lambda: attacker.captured[-1][1]),
            (3, lambda: old)]  # a replay from before the window
        for reason, make in attacks:
            for _ in range(FORGED_EACH):
                attacker.until_counted(reason, make)
        counts = _counts(attacker.status)
        print(f"quad1 refused (unsigned, bad signature, replayed, out of window): {counts}")
        assert all(c >= FORGED_EACH for c in counts)
        # quad2 captured: its own private key, the one file of the run's key folder it holds
        (key_dir,) = tmp_path.glob(".*.keys")
        quad2 = read_signer(key_dir / "quad2.key")

        def as_station() -> VirtualLeaderCommand:  # a command naming the station, quad2's key
            return sign_message(attacker.forge(bytes(SIGNATURE_BYTES)), quad2)

        captured: list[Callable[[], VirtualLeaderCommand | CommandRelay]] = [
            as_station,  # on the uplink
            lambda: attacker.relay(as_station(), 2, quad2),  # relayed as itself
            lambda: attacker.relay(attacker.captured[-1][1], 3, quad2)]  # as quad3
        for make_captured in captured:
            for _ in range(FORGED_EACH):
                attacker.until_counted(BAD_SIGNATURE, make_captured)
        bad = _counts(attacker.status)[BAD_SIGNATURE]
        print(f"quad1 refused {bad - counts[BAD_SIGNATURE]} messages signed with quad2's key")
        assert bad - counts[BAD_SIGNATURE] >= len(captured) * FORGED_EACH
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
    assert re.search(r"refused \d+ unsigned message\(s\) on the uplink claiming to be from "
                     "'formation1/ground_station'", log)
    # the latest refusal of a line names its channel (the relayer named) and its claim
    assert re.search(r"refused \d+ bad_signature message\(s\) on the relay from quad[23] "
                     "claiming to be from '(quad3|formation1/ground_station)'", log)
