"""A bag's disk that fills mid-run: the recording stops, the flight goes on, the run says so.

``test_short.yaml`` (both formations) flies in lockstep with its bag folder on a
real tmpfs of 1 MiB (the ``tmpfs`` fixture of ``test/conftest.py``: root only), which
the recorder and the two formations' processes fill within seconds. The recorder
must stop with its distinct exit status and not be respawned, the clock must go
on, every quadcopter must end the run in its slot (the live status: the bag ends
where the disk filled), and the run must end with the disk-full line and
``DISK_FULL_EXIT``, leaving no half-written file and a bag that the project's
reader and rosbags open. A tmpfs too small for even the writers' reserves is
refused before anything starts, with exit 2.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

from rosbags.highlevel import AnyReader

from qf_bag.errors import DISK_FULL_EXIT
from qf_bag.reader import topics

from .conftest import BEHAVIOUR_RUN, KEEP_BAGS, ROOT, bag_folder, free_domain_id

MISSION = "test_short.yaml"
DURATION = "12"  # [s; mission time] through most of the join: the disk is full by then
RUN_TIMEOUT = 240.0  # [s; wall] (about 50 s on the 2-core machine)
DISK_FULL_LINE = re.compile(r"qf: disk full at (\S+): the bag holds (\d+) messages up to "
                            r"t = ([\d.]+) s; recording stopped, the flight went on")
HALF_WRITTEN = (".recovering", ".joining", ".reserve", ".tmp")


def run_mission(bag_dir: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, ROS_DOMAIN_ID=str(free_domain_id()),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.run(
        [sys.executable, str(ROOT / "tools" / "run_mission.py"), "--mission",
         str(ROOT / "missions" / MISSION), "--bag-dir", str(bag_dir), "--quiet", *extra],
        capture_output=True, text=True, timeout=RUN_TIMEOUT, env=env, cwd=ROOT)


def test_a_disk_that_fills_stops_the_recording_not_the_flight(
        tmpfs: Callable[[str], Path], tmp_path: Path) -> None:
    small_disk = tmpfs("1m")
    result = run_mission(small_disk, *BEHAVIOUR_RUN, "--duration", DURATION)
    output = f"stdout:\n{result.stdout}\nstderr:\n{result.stderr}"
    assert result.returncode == DISK_FULL_EXIT, output
    assert "Traceback" not in result.stderr, output
    said = DISK_FULL_LINE.search(result.stdout)
    assert said is not None, output
    bag, messages = Path(said.group(1)), int(said.group(2))
    # stopped once, for good: no respawn into the full disk, nothing else died
    assert "[respawn] /recorder stopped: disk full (exit code 3); not respawned" in result.stdout
    assert "started again" not in result.stdout and "died unexpectedly" not in result.stdout
    assert "did not end cleanly" not in result.stderr, output
    log = (bag.parent / f".{bag.name}.logs" / "recorder.log").read_text()
    assert "disk full at" in log and "kept" in log, log
    # the flight went on to its end, every quadcopter in its slot
    assert "qf: at the end, from the live status:" in result.stdout, output
    assert "; within 1 m" in result.stdout, output
    left = [p.name for p in small_disk.rglob("*") if p.name.endswith(HALF_WRITTEN)]
    assert not left, left
    # what the bag holds, every reader reads, and the line counted right
    assert 0 < messages == sum(n for _, n in topics(bag).values())
    with AnyReader([bag]) as reader:
        assert reader.message_count == messages
        assert any(c.topic.endswith("/odom") for c in reader.connections)
    if os.environ.get(KEEP_BAGS):  # for docs/faults.md, off the tmpfs before it goes
        shutil.copytree(bag, bag_folder("disk_full", tmp_path) / bag.name)


def test_a_disk_without_room_to_start_is_refused_before_anything_flies(
        tmpfs: Callable[[str], Path]) -> None:
    disk = tmpfs("256k")
    result = run_mission(disk, "--clock", "lockstep")
    assert result.returncode == 2, result.stderr
    assert f"run_mission: no room to record in {disk}" in result.stderr, result.stderr
    assert "recording to" not in result.stdout and "Traceback" not in result.stderr
    assert list(disk.iterdir()) == []
