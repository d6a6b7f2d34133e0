"""Ctrl-C or SIGTERM at any moment of a run: exit 130/143, a complete bag, no orphan, no traceback.

The moments: start-up (the node processes still import), the discovery wait
(before the run says it flies), flying, right after a scripted fault was
applied, and during the shutdown itself (a second signal). The delays are
drawn from a seeded generator, so a failure names a reproducible moment.
``QF_INTERRUPT_RUNS`` sets how many runs (default 5, one per moment; ``make test-long``
flies 20).
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from qf_bag.reader import topics

from .conftest import ROOT, free_domain_id, processes_in_domain

MOMENTS = ("start-up", "discovery", "flying", "fault", "shutdown")
RUNS = int(os.environ.get("QF_INTERRUPT_RUNS", "5"))
SEED = 20261214
WAIT_TIMEOUT = 120.0  # [s] for the line that marks a moment
STOP_TIMEOUT = 120.0  # [s] for the run to end once interrupted
_rng = random.Random(SEED)
CASES = [(MOMENTS[k % len(MOMENTS)], (signal.SIGINT, signal.SIGTERM)[k % 2], _rng.random())
         for k in range(RUNS)]


def _wait_for_line(run: subprocess.Popen[str], marker: str) -> None:
    assert run.stdout is not None
    deadline = time.monotonic() + WAIT_TIMEOUT
    for line in run.stdout:
        if marker in line:
            return
        if time.monotonic() > deadline:
            break
    pytest.fail(f"run ended or timed out before printing {marker!r}")


@pytest.mark.parametrize(("moment", "signum", "draw"), CASES,
                         ids=[f"{m}-{signal.Signals(s).name}-{k}"
                              for k, (m, s, _) in enumerate(CASES)])
def test_interrupted_run_ends_cleanly(moment: str, signum: int, draw: float,
                                      tmp_path: Path) -> None:
    domain = str(free_domain_id())
    env = dict(os.environ, ROS_DOMAIN_ID=domain, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    run = subprocess.Popen(
        [sys.executable, "-u", str(ROOT / "tools" / "run_mission.py"), "--mission",
         str(ROOT / "missions" / "test_interrupt.yaml"), "--bag-dir", str(tmp_path),
         "--quiet", "--layout", "per-formation"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    try:
        if moment == "start-up":
            time.sleep(0.2 + 3.0 * draw)  # somewhere in the node processes' imports
        elif moment == "discovery":
            _wait_for_line(run, "recording to")
            time.sleep(1.0 * draw)
        elif moment == "flying":
            _wait_for_line(run, "flying")
            time.sleep(2.0 * draw)
        elif moment == "fault":
            _wait_for_line(run, "[fault")
        else:  # shutdown: the first signal starts it, the second lands in it
            _wait_for_line(run, "flying")
        run.send_signal(signum)
        if moment == "shutdown":
            time.sleep(0.1 + 0.5 * draw)
            if run.poll() is None:
                run.send_signal(signal.SIGINT)
        _, stderr = run.communicate(timeout=STOP_TIMEOUT)
    finally:
        if run.poll() is None:
            run.kill()
            run.communicate()
    assert run.returncode == 128 + signum, stderr
    assert "Traceback" not in stderr, stderr
    logs = [p for p in tmp_path.glob(".*.logs/*.log")]
    for log in logs:
        text = log.read_text(errors="replace")
        assert "Traceback" not in text, f"{log.name}:\n{text[-3000:]}"
    assert not processes_in_domain(domain), "orphan node processes"
    bags = [p for p in tmp_path.iterdir() if not p.name.startswith(".")]
    if not bags:  # stopped before the recorder opened the bag: it must say so
        assert moment in ("start-up", "discovery"), f"no bag after an interrupt while {moment}"
        started = any(tmp_path.glob(".*.logs"))  # the script had started node processes
        assert not started or "nothing was recorded" in stderr, stderr
    elif moment in ("start-up", "discovery") and "nothing readable was recorded" in stderr:
        pass  # the recorder had opened the bag but not yet written a message
    else:
        (bag,) = bags
        assert (bag / "metadata.yaml").is_file(), f"bag not closed: {stderr}"
        # stopped before the recorder subscribed: a complete bag of no topic is right
        assert topics(bag) or moment in ("start-up", "discovery"), \
            "the closed bag lists no topic"
