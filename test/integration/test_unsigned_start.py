"""A station or agent without its keys refuses to start, unless told to run unsigned."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from qf_core.signing import write_run_keys

from .conftest import ROOT, free_domain_id

START_TIMEOUT = 60.0  # [s] for a node to refuse its parameters and exit


def _node(module: str, *parameters: str) -> subprocess.Popen[str]:
    env = dict(os.environ, ROS_DOMAIN_ID=str(free_domain_id()),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    args = [sys.executable, "-m", module, "--ros-args"]
    for parameter in parameters:
        args += ["-p", parameter]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env, cwd=ROOT)


def test_an_agent_without_a_key_exits_2_and_says_why() -> None:
    node = _node("qf_agent.agent_node", "agent:=1")
    out, _ = node.communicate(timeout=START_TIMEOUT)
    assert node.returncode == 2, out
    assert "quad1: no key_file given, and messages are signed by default" in out
    assert "signing:=false" in out


def test_a_station_without_its_peers_public_key_exits_2_and_says_why(tmp_path: Path) -> None:
    keys = write_run_keys(tmp_path / "keys", ("formation1/ground_station",))
    mission = str(ROOT / "missions" / "test_two_formations.yaml")
    node = _node("qf_ground_station.ground_station_node", f"mission_file:={mission}",
                 "peer_formation:=2",
                 f"key_file:={keys.private('formation1/ground_station')}",
                 f"public_keys:={keys.public}")
    out, _ = node.communicate(timeout=START_TIMEOUT)
    assert node.returncode == 2, out
    assert "public key file" in out and "formation2_ground_station.pub: cannot be read" in out


def test_a_key_file_others_can_read_is_refused(tmp_path: Path) -> None:
    keys = write_run_keys(tmp_path / "keys", ("quad1", "formation1/ground_station"))
    keys.private("quad1").chmod(0o644)
    node = _node("qf_agent.agent_node", "agent:=1", f"key_file:={keys.private('quad1')}",
                 f"public_keys:={keys.public}")
    out, _ = node.communicate(timeout=START_TIMEOUT)
    assert node.returncode == 2, out
    assert "expected mode 0600 (owner only) but found 0644" in out


def test_an_unsigned_agent_starts_and_warns() -> None:
    node = _node("qf_agent.agent_node", "agent:=1", "signing:=false")
    try:
        assert node.stdout is not None
        for line in node.stdout:
            if "signing:=false: accepting UNSIGNED commands" in line:
                assert "WARN" in line
                break
        else:
            raise AssertionError("no warning about running unsigned")
    finally:
        node.terminate()
        node.communicate(timeout=START_TIMEOUT)
