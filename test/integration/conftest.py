"""Graph tests: fly real missions through run_mission.py and read the bags back.

Each run gets its own ROS_DOMAIN_ID and localhost-only discovery, so runs and
tests on one host do not hear each other.
"""

from __future__ import annotations

import contextlib
import os
import random
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
_rng = random.Random(os.getpid() ^ int.from_bytes(os.urandom(4), "little"))


def domains_in_use() -> set[int]:
    """ROS_DOMAIN_IDs set in the environment of any process on this host."""
    used = set()
    for proc in Path("/proc").iterdir():
        try:
            environ = (proc / "environ").read_bytes().split(b"\0")
        except OSError:
            continue
        for entry in environ:
            if entry.startswith(b"ROS_DOMAIN_ID="):
                with contextlib.suppress(ValueError):
                    used.add(int(entry.split(b"=", 1)[1]))
    return used


def free_domain_id() -> int:
    """A domain no other process on this host uses, so concurrent runs never meet."""
    used = domains_in_use()
    free = [d for d in range(1, 101) if d not in used]
    return _rng.choice(free or list(range(1, 101)))


def processes_in_domain(domain: str) -> list[str]:
    """Command lines of qf node processes still running in ``domain``."""
    found = []
    for proc in Path("/proc").iterdir():
        try:
            environ = (proc / "environ").read_bytes().split(b"\0")
            cmdline = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        in_domain = f"ROS_DOMAIN_ID={domain}".encode() in environ
        if in_domain and "qf_" in cmdline and "pytest" not in cmdline:
            found.append(cmdline)
    return found


def run_tool(env: dict[str, str], *args: str,
             timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    """``python ARGS...`` in the repository, with ``env`` (a run's ROS_DOMAIN_ID)."""
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env,
                          timeout=timeout, cwd=ROOT)


def start_live_run(mission: str, tmp: Path, *extra: str, startup_timeout: float
                   ) -> tuple[subprocess.Popen[str], dict[str, str]]:
    """Start ``run_mission.py`` on ``missions/<mission>`` in a domain of its own; return
    once it says it flies (the caller stops it), with the environment to reach it."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(free_domain_id()),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    run = subprocess.Popen(
        [sys.executable, str(ROOT / "tools" / "run_mission.py"), "--mission",
         str(ROOT / "missions" / mission), "--bag-dir", str(tmp), "--quiet", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    assert run.stdout is not None
    deadline = time.monotonic() + startup_timeout
    for line in run.stdout:
        if "flying" in line or time.monotonic() > deadline:
            break
    if run.poll() is not None:
        run.communicate(timeout=60)
        pytest.fail("run_mission ended before flying")
    return run, env


def finish(process: subprocess.Popen[str], timeout: float) -> tuple[str, str]:
    """Wait for a started run to end by itself; kill it after ``timeout`` [s]. Its output."""
    try:
        return process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        return process.communicate()


def wait_until(predicate: Callable[[], bool], what: str, timeout: float) -> None:
    """Return once ``predicate()`` holds; fail naming ``what`` after ``timeout`` [s; wall]."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
    raise AssertionError(f"timed out waiting for {what}")


@dataclass
class FlownMission:
    returncode: int
    stdout: str
    stderr: str
    bag: Path


long_test = pytest.mark.skipif(
    os.environ.get("QF_LONG") != "1",
    reason="a long graph test, opt-in to keep make test short on 2 cores: QF_LONG=1 or "
           "make test-long")
"""Marks a graph test that ``make test`` skips and ``make test-long`` runs."""

KEEP_BAGS = "QF_FAULT_BAGS"
"""Environment variable: a folder where the fault tests leave their bags, one folder per
test (``tools/fault_table.py`` builds docs/faults.md from them)."""


def bag_folder(name: str, tmp: Path) -> Path:
    """Where a fault test's run goes: ``$QF_FAULT_BAGS/<name>`` when set, else ``tmp``."""
    kept = os.environ.get(KEEP_BAGS)
    if not kept:
        return tmp
    folder = Path(kept) / name
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def fly(mission: str, tmp: Path, *extra: str, timeout: float = 600.0,
        tool: str = "run_mission.py") -> FlownMission:
    """Run ``tools/<tool>`` (default run_mission.py) on ``missions/<mission>`` into ``tmp``."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(free_domain_id())
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    result = subprocess.run(
        [sys.executable, str(ROOT / "tools" / tool), "--mission",
         str(ROOT / "missions" / mission), "--bag-dir", str(tmp), "--quiet", *extra],
        capture_output=True, text=True, timeout=timeout, env=env, cwd=ROOT,
    )
    bags = sorted(p for p in tmp.iterdir() if (p / "metadata.yaml").is_file())
    if not bags:
        pytest.fail(f"no bag written\nstdout:\n{result.stdout}\nstderr:\n{result.stderr}")
    return FlownMission(result.returncode, result.stdout, result.stderr, bags[-1])


# Behaviour, not speed, is what the flight tests check: they fly on lockstep sim
# time, so what they measure does not depend on the machine's load, in the
# composed layout (the plants and agents of a formation share a process; the
# stations and the recorder run alone in every layout, so a killed station
# takes no quadcopter with it).
BEHAVIOUR_RUN = ("--clock", "lockstep", "--layout", "per-formation")


@pytest.fixture(scope="session")
def two_formations(tmp_path_factory: pytest.TempPathFactory) -> FlownMission:
    """Both formations, no faults: the reference run for the failover tests too."""
    return fly("test_two_formations.yaml",
               bag_folder("two_formations", tmp_path_factory.mktemp("two_formations")),
               *BEHAVIOUR_RUN)


@pytest.fixture(scope="session")
def failover(tmp_path_factory: pytest.TempPathFactory) -> FlownMission:
    """The same plan with link cuts, a relay cut and a killed ground station."""
    return fly("test_failover_short.yaml",
               bag_folder("failover", tmp_path_factory.mktemp("failover")), *BEHAVIOUR_RUN)


SUMMARY_PROPERTY = "summary_line"
"""A test's ``record_property`` name for a line ``make test`` prints at its end (the
soak's wall time and real-time factor), visible without ``-s``."""


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    for reports in terminalreporter.stats.values():
        for report in reports:
            for name, value in getattr(report, "user_properties", ()):
                if name == SUMMARY_PROPERTY and getattr(report, "when", "") == "call":
                    terminalreporter.write_line(str(value))
