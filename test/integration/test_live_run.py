"""A running mission seen from outside: topic echo, live fault injection, Ctrl-C.

While formation 1 flies, ``qf_topic.py echo`` prints a status in the YAML form
of ``ros2 topic echo``, ``qf_fault.py`` cuts and restores quad 2's uplink (the
agent flies on a relay meanwhile), and then the run is interrupted with SIGINT:
every node stops, and the bag is complete and readable.
"""

from __future__ import annotations

import signal
import subprocess
from pathlib import Path

import yaml

from qf_bag.reader import read_messages, topics

from .conftest import ROOT, processes_in_domain, run_tool, start_live_run, wait_until

TOOLS = ROOT / "tools"
STARTUP_TIMEOUT = 120.0  # [s] until the run says it flies
CONDITION_TIMEOUT = 30.0  # [s] for each awaited condition


def _tool(env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    return run_tool(env, *args)


def _status_of(env: dict[str, str], agent: int) -> dict[str, object]:
    result = _tool(env, str(TOOLS / "qf_topic.py"), "echo", f"/formation1/quad{agent}/status",
                   "--once")
    assert result.returncode == 0, result.stderr
    document = result.stdout.split("---")[0]
    return yaml.safe_load(document)


def _wait_for(predicate, what: str) -> None:  # type: ignore[no-untyped-def]
    wait_until(predicate, what, CONDITION_TIMEOUT)


def test_echo_live_faults_and_interrupt(tmp_path: Path) -> None:
    run, env = start_live_run("test_formation1_short.yaml", tmp_path, "--duration", "600",
                              "--clock", "wall", startup_timeout=STARTUP_TIMEOUT)
    try:

        # ros2-echo YAML: header first, every AgentStatus field, units as floats
        status = _status_of(env, 1)
        assert list(status)[:3] == ["header", "agent", "formation"]
        assert status["agent"] == 1 and status["scheme"] == "servo"
        assert set(status["position"]) == {"x", "y", "z"}  # type: ignore[arg-type]
        assert isinstance(status["header"]["stamp"]["sec"], int)  # type: ignore[index]

        # live fault on the real message path: quad2 falls back on a relay
        cut = _tool(env, str(TOOLS / "qf_fault.py"), "cut-uplink", "2")
        assert cut.returncode == 0 and "cut_uplinks [2]" in cut.stdout, cut.stdout + cut.stderr
        _wait_for(lambda: str(_status_of(env, 2)["command_source"]).startswith("relay:quad"),
                  "quad2 to fly on a relay")
        restore = _tool(env, str(TOOLS / "qf_fault.py"), "restore-uplink", "2")
        assert restore.returncode == 0, restore.stderr
        _wait_for(lambda: _status_of(env, 2)["command_source"] == "ground_station",
                  "quad2 back on its uplink")
    finally:
        run.send_signal(signal.SIGINT)
        _, stderr = run.communicate(timeout=120)
    assert run.returncode == 130, stderr
    assert not processes_in_domain(env["ROS_DOMAIN_ID"]), "orphan node processes"
    (bag,) = [p for p in tmp_path.iterdir() if (p / "metadata.yaml").is_file()]
    recorded = topics(bag)
    assert recorded["/formation1/quad2/status"][1] > 0
    sources = {m.message.command_source for m in read_messages(bag, ["/formation1/quad2/status"])}
    assert {"ground_station", "relay:quad1"} <= sources or {"ground_station",
                                                            "relay:quad3"} <= sources
