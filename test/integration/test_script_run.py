"""``run_mission.py --script FILE``: a qf_client script flies the run and ends it, in lockstep.

1. A script that does not exist is refused (exit 2, the file named) before anything
   starts.
2. ``examples/first_flight.py`` on ``missions/interactive.yaml``: both formations take
   off, fly to their points and land; the run exits 0 (the script's code) and its bag
   shows the legs: each virtual leader climbed to its height and reached its point,
   every quadcopter climbed with it and ended on the ground.
3. A script on a planned mission: it waits for both formations, finds the lockstep
   clock from ``QF_CLOCK``, sleeps on sim time, holds a formation, and exits 7; the run
   ends with it (before its plan does), exits 7 and still writes its summary.
"""

from __future__ import annotations

import json
import os
import re
import runpy
from pathlib import Path

import numpy as np
import pytest

from .conftest import BEHAVIOUR_RUN, ROOT, FlownMission, fly, run_tool
from .flight_data import run

FIRST_FLIGHT = ROOT / "examples" / "first_flight.py"
POINTS: dict[int, tuple[float, float, float]] = runpy.run_path(str(FIRST_FLIGHT))["POINTS"]
"""Where the example flies each formation [m; world] (its own table)."""
AT_POINT = 0.5  # [m] a virtual leader counts as at its point within this
ON_GROUND = 0.3  # [m] height of a landed quadcopter's body
IN_SLOT = 1.0  # [m] a quadcopter's highest point against its formation's height
FORMATIONS = {1: (1, 2, 3), 2: (4, 5, 6, 7)}
SLEEP_LATE = 0.5  # [s; sim] a sleep may end this late (the script's thread not run at once)
PROBE = '''
import sys
from qf_client import Fleet, RunClock
with Fleet(formations=(1, 2)) as fleet:
    assert fleet.clock == RunClock.LOCKSTEP, fleet.clock
    start = fleet.now
    fleet.sleep(2.0)
    print(f"probe: formations {fleet.formations}, slept {fleet.now - start:.3f} sim s")
    print("probe:", fleet.formation(2).hold().wait(timeout=30).message)
sys.exit(7)
'''


def test_a_script_that_does_not_exist_is_refused_before_anything_flies(tmp_path: Path
                                                                        ) -> None:
    missing = tmp_path / "no_such_script.py"
    result = run_tool(dict(os.environ), str(ROOT / "tools" / "run_mission.py"),
                      "--mission", str(ROOT / "missions" / "test_short.yaml"), "--bag-dir",
                      str(tmp_path), "--clock", "lockstep", "--script", str(missing))
    assert result.returncode == 2, result.stdout + result.stderr
    assert f"--script {missing}: no such file" in result.stderr
    assert not list(tmp_path.glob("*/metadata.yaml"))


@pytest.fixture(scope="module")
def first_flight_run(tmp_path_factory: pytest.TempPathFactory) -> FlownMission:
    return fly("interactive.yaml", tmp_path_factory.mktemp("first_flight"), *BEHAVIOUR_RUN,
               "--script", str(FIRST_FLIGHT))


def test_first_flight_ends_the_run_with_its_exit_code_0(first_flight_run: FlownMission
                                                          ) -> None:
    assert first_flight_run.returncode == 0, (first_flight_run.stdout
                                              + first_flight_run.stderr)[-4000:]
    for step in ("took off:", "arrived:", "landed:"):
        assert step in first_flight_run.stdout
    assert (first_flight_run.bag / "summary.json").is_file()


def test_first_flight_s_bag_shows_the_climb_the_leg_and_the_landing(
        first_flight_run: FlownMission) -> None:
    data = run(first_flight_run.bag)
    for formation, point in POINTS.items():
        leader = data.leaders[formation].position
        assert leader[:, 2].max() == pytest.approx(point[2], abs=AT_POINT)  # took off
        reached = np.linalg.norm(leader - np.array(point), axis=1)
        print(f"formation {formation}: closest to {point}: {reached.min():.3f} m")
        assert reached.min() < AT_POINT  # flew its leg
        for agent in FORMATIONS[formation]:
            height = data.quads[agent].odom.position[:, 2]
            assert height.max() == pytest.approx(point[2], abs=IN_SLOT), f"quad{agent}"
            assert height[-1] < ON_GROUND, f"quad{agent} did not land"


def test_a_script_ends_a_planned_run_early_with_its_exit_code(tmp_path: Path) -> None:
    probe = tmp_path / "probe.py"
    probe.write_text(PROBE)
    flown = fly("test_short.yaml", tmp_path, *BEHAVIOUR_RUN, "--script", str(probe))
    said = flown.stdout + flown.stderr
    assert flown.returncode == 7, said[-4000:]
    slept = re.search(r"probe: formations \(1, 2\), slept (\S+) sim s", flown.stdout)
    assert slept is not None, said[-4000:]
    assert 2.0 <= float(slept.group(1)) < 2.0 + SLEEP_LATE, said[-4000:]
    assert "probe: formation 2 held at" in flown.stdout, said[-4000:]
    summary = json.loads((flown.bag / "summary.json").read_text())
    assert summary["clock"] == "lockstep"
