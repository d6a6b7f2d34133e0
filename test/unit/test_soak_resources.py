"""The soak's verdict on a run's processes: RSS growth and descriptors after warm-up."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest

from qf_bench.procs import RunProcesses, Snapshot
from qf_bench.soak import soak_resources

MIB = 2**20


def snap(rss: dict[int, int], fds: dict[int, int]) -> Snapshot:
    return Snapshot(0.0, {pid: 0.0 for pid in rss}, rss, fds)


def test_growth_is_measured_from_the_last_warm_up_sample_to_the_largest_after_it() -> None:
    samples = [(10.0, snap({1: 50 * MIB, 2: 100 * MIB}, {1: 9, 2: 30})),
               (200.0, snap({1: 100 * MIB, 2: 100 * MIB}, {1: 9, 2: 30})),  # warm-up ends
               (300.0, snap({1: 104 * MIB, 2: 99 * MIB}, {1: 9, 2: 30})),
               (400.0, snap({1: 102 * MIB, 2: 100 * MIB}, {1: 9, 2: 31}))]
    result = soak_resources(samples, 250.0, {1: 'run_mission', 2: 'recorder'})
    one, two = result.drifts
    assert (one.pid, one.name, one.samples) == (1, 'run_mission', 2)
    assert one.rss_growth == pytest.approx(0.04)
    assert one.fds_constant
    assert two.rss_growth == 0.0
    assert two.fds_after == (30, 31) and not two.fds_constant
    assert '+4.00 %' in one.describe() and 'fds 30 -> [30, 31]' in two.describe()
    # 104 MiB at 300 s, 102 MiB at 400 s: falling at 2 MiB per 100 s of sim time
    assert one.rss_slope == pytest.approx(-2 * MIB / 100.0)
    assert two.rss_slope == pytest.approx(MIB / 100.0)
    assert two.projected_growth(3600.0) == pytest.approx(0.36)
    assert '+36.00 MiB per sim hour' in two.describe()
    assert result.started_after == () and result.ended_after == ()


def test_processes_that_start_or_end_after_warm_up_are_named() -> None:
    samples = [(1.0, snap({1: MIB, 2: MIB}, {1: 3, 2: 3})),
               (5.0, snap({1: MIB, 3: MIB}, {1: 3, 3: 3}))]
    result = soak_resources(samples, 2.0, {})
    assert result.started_after == (3,) and result.ended_after == (2,)
    assert [d.samples for d in result.drifts] == [1, 0]


@pytest.mark.parametrize('warm_up_end', [0.5, 9.0])
def test_a_soak_without_samples_on_both_sides_of_warm_up_is_refused(warm_up_end: float) -> None:
    samples = [(1.0, snap({1: MIB}, {1: 3})), (5.0, snap({1: MIB}, {1: 3}))]
    with pytest.raises(ValueError, match='expected samples before and after'):
        soak_resources(samples, warm_up_end, {})


def test_the_sampler_counts_the_descriptors_a_process_opens() -> None:
    child = subprocess.Popen(
        [sys.executable, '-c', 'import sys\nprint("ready", flush=True)\nsys.stdin.readline()\n'
         'files = [open("/dev/null") for _ in range(5)]\nprint("open", flush=True)\n'
         'sys.stdin.readline()'],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        env=dict(os.environ, ROS_DOMAIN_ID='101'))  # beyond the domains runs take
    assert child.stdin is not None and child.stdout is not None
    try:
        # sampled once the interpreter has started: it opens and closes files as it does
        assert child.stdout.readline() == 'ready\n'
        procs = RunProcesses(101, child.pid)
        before = procs.sample()
        child.stdin.write('\n')
        child.stdin.flush()
        assert child.stdout.readline() == 'open\n'
        after = procs.sample()
    finally:
        child.communicate('\n', timeout=10)
    assert list(after.fds) == [child.pid]
    assert after.fds[child.pid] == before.fds[child.pid] + 5
    assert after.rss_bytes[child.pid] > 0
    assert '-c' in procs.names[child.pid]


def test_the_sampler_keeps_the_descendants_of_the_root_in_the_runs_domain_only() -> None:
    root = subprocess.Popen(
        [sys.executable, '-c', 'import os, subprocess, time\n'
         'kids = [subprocess.Popen(["sh", "-c", "sleep 60 & wait"]),\n'
         '        subprocess.Popen(["sleep", "60"], env=dict(os.environ, ROS_DOMAIN_ID="7"))]\n'
         'print(*[k.pid for k in kids], flush=True)\n'
         'time.sleep(60)'],
        stdout=subprocess.PIPE, text=True, start_new_session=True,
        env=dict(os.environ, ROS_DOMAIN_ID='101'))
    assert root.stdout is not None
    try:
        shell, elsewhere = map(int, root.stdout.readline().split())
        procs = RunProcesses(101, root.pid)
        for _ in range(100):  # until the shell has started its sleeper
            members = set(procs.sample().cpu_s)
            if len(members) == 3:
                break
    finally:
        os.killpg(root.pid, signal.SIGKILL)  # its group: the root, the shell, the sleepers
        root.communicate(timeout=10)
    assert {root.pid, shell} < members and elsewhere not in members
    assert procs.names[shell] == 'sh -c sleep 60 & wait'
    (grandchild,) = members - {root.pid, shell}
    assert procs.names[grandchild] == 'sleep 60'
