"""A running formation reshapes, takes a quadcopter in and releases it (issue 11, 2-3).

Against a live lockstep run of formation 1 (capped at twice real time, so the
tools' wall-clock discovery does not fall far behind the sim), ``qf_fleet.py``
calls the station's services as an operator would: a reshape whose slots cross
is refused with the pair named, a named shape is accepted and flown; a
quadcopter whose number is in use is refused, quad 8 is started by the run and
joins on its join leg, then is released, lands and is dropped. The bag records
quad 8's topics too. Waits are on conditions, never on fixed sleeps.
"""

from __future__ import annotations

import signal
import subprocess
from pathlib import Path

import yaml

from qf_bag.reader import read_messages, topics

from .conftest import (
    ROOT,
    long_test,
    processes_in_domain,
    run_tool,
    start_live_run,
    wait_until,
)

pytestmark = long_test

TOOLS = ROOT / "tools"
STARTUP_TIMEOUT = 180.0  # [s; wall] until the run says it flies (a loaded 2-core host)
CONDITION_TIMEOUT = 120.0  # [s; wall] for each awaited condition
SWAPPED = ["20", "-20", "0", "-10", "0", "0", "20", "20", "0"]  # quads 1 and 2 exchange slots


def _fleet(env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    return run_tool(env, str(TOOLS / "qf_fleet.py"), *args, timeout=120.0)


def _echo(env: dict[str, str], topic: str) -> dict[str, object]:
    result = run_tool(env, str(TOOLS / "qf_topic.py"), "echo", topic, "--once", "--no-arr")
    assert result.returncode == 0, result.stderr
    # Fast DDS may print a transport error line on stdout of a loaded host: not YAML
    lines = [line for line in result.stdout.split("---")[0].splitlines()
             if not line.startswith("\x1b")]
    return yaml.safe_load("\n".join(lines))


def _height(env: dict[str, str], agent: int) -> float:
    position = _echo(env, f"/formation1/quad{agent}/status")["position"]
    assert isinstance(position, dict)
    return float(position["z"])


def _wait_for(predicate, what: str) -> None:  # type: ignore[no-untyped-def]
    wait_until(predicate, what, CONDITION_TIMEOUT)


def test_reshape_add_and_remove_in_a_live_run(tmp_path: Path) -> None:
    run, env = start_live_run("test_formation1_short.yaml", tmp_path, "--clock", "lockstep",
                              "--max-speed", "2", "--duration", "3600",
                              startup_timeout=STARTUP_TIMEOUT)
    try:
        _wait_for(lambda: _echo(env, "/formation1/ground_station/status")["phase"]
                  not in ("waiting", "ready"), "the mission to start")

        crossing = _fleet(env, "reshape", "--formation", "1", "--offsets", *SWAPPED,
                          "--duration", "6")
        print(crossing.stdout)
        assert crossing.returncode == 1, crossing.stdout + crossing.stderr
        assert "quadcopters 1 and 2" in crossing.stdout
        assert "into the transition" in crossing.stdout

        shaped = _fleet(env, "reshape", "--formation", "1", "--shape", "triangle",
                        "--spacing", "20", "--duration", "6")
        assert shaped.returncode == 0, shaped.stdout + shaped.stderr
        _wait_for(lambda: _echo(env, "/formation1/ground_station/status")["shape"]
                  == "triangle", "the station to report the triangle")

        in_use = _fleet(env, "add-quad", "--formation", "1", "--id", "2", "--offset", "0",
                        "-40", "0")
        assert in_use.returncode == 1 and "quadcopter 2 is in use" in in_use.stdout, \
            in_use.stdout + in_use.stderr
        added: list[subprocess.CompletedProcess[str]] = []

        def add() -> bool:  # refused while the reshape still runs: one change at a time
            added.append(_fleet(env, "add-quad", "--formation", "1", "--id", "8", "--offset",
                                "0", "-40", "0"))
            return "a transition runs" not in added[-1].stdout
        _wait_for(add, "the station to take a new quadcopter")
        assert added[-1].returncode == 0, added[-1].stdout + added[-1].stderr
        _wait_for(lambda: _height(env, 8) > 5.0, "quad8 to take off on its join leg")
        removed = _fleet(env, "remove-quad", "8")
        assert removed.returncode == 0, removed.stdout + removed.stderr
        _wait_for(lambda: _echo(env, "/formation1/quad8/status")["mode"] == "landed",
                  "quad8 to land")
    finally:
        run.send_signal(signal.SIGINT)
        _, stderr = run.communicate(timeout=180)
    assert run.returncode == 130, stderr
    assert not processes_in_domain(env["ROS_DOMAIN_ID"]), "orphan node processes"
    (bag,) = [p for p in tmp_path.iterdir() if (p / "metadata.yaml").is_file()]
    recorded = topics(bag)
    assert recorded["/formation1/quad8/odom"][1] > 0 and recorded["/formation1/quad8/status"][1]
    members = [list(m.message.members) for m in
               read_messages(bag, ["/formation1/ground_station/status"])]
    assert [1, 2, 3, 8] in members and members[-1] == [1, 2, 3]
