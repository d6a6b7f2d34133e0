"""A script's life: checked before a run starts, its exit code, stopped when the run ends.

``qf_bringup.script`` runs a real child interpreter here (no graph); ``run_script`` of
qf_client is run with a stand-in fleet, so no ROS domain is needed.
"""

from __future__ import annotations

import signal
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

import qf_client.script
from qf_bringup.script import Script, exit_code, script_problem
from qf_client import GoalRefused, Outcome, run_script
from qf_client.outcome import Ending
from qf_core.names import SCRIPT_CLOCK_ENV


def test_a_script_that_cannot_run_is_named_with_why(tmp_path: Path) -> None:
    assert script_problem(tmp_path / "none.py") == f"--script {tmp_path / 'none.py'}: no such file"
    assert script_problem(tmp_path) == f"--script {tmp_path}: not a file"
    (tmp_path / "ok.py").write_text("pass\n")
    assert script_problem(tmp_path / "ok.py") is None


def test_exit_codes_are_the_shell_s() -> None:
    assert [exit_code(0), exit_code(3), exit_code(-signal.SIGINT)] == [0, 3, 130]


def _started(tmp_path: Path, body: str) -> Script:
    path = tmp_path / "script.py"
    path.write_text(body)
    script = Script(path)
    script.start({"PATH": "/usr/bin:/bin"}, "lockstep")
    return script


def _wait(script: Script) -> int:
    assert script.popen is not None
    script.popen.wait(timeout=30)
    code = script.poll()
    assert code is not None
    return code


def test_the_script_is_told_the_run_s_clock_and_its_code_is_the_run_s(tmp_path: Path) -> None:
    script = _started(tmp_path, "import os, sys\n"
                                f"sys.exit(0 if os.environ['{SCRIPT_CLOCK_ENV}'] == 'lockstep'"
                                " else 5)\n")
    assert _wait(script) == 0
    assert script.verdict("run_mission") == 0
    failing = _started(tmp_path, "raise SystemExit(4)\n")
    assert _wait(failing) == 4 and failing.verdict("run_mission") == 4


def test_a_script_the_run_outlives_is_stopped_and_the_run_fails(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    script = _started(tmp_path, "import time\nprint('up', flush=True)\ntime.sleep(600)\n")
    assert script.poll() is None
    script.stop()
    assert script.poll() is not None and script.stopped
    assert script.verdict("run_mission") == 1
    assert "the run ended before the script" in capsys.readouterr().err


class _Fleet:
    """Stands in for :class:`qf_client.Fleet`: a context manager that was closed or not."""

    closed = False

    def __init__(self, **options: Any) -> None:
        self.options = options

    def __enter__(self) -> _Fleet:
        return self

    def __exit__(self, *exc: object) -> None:
        _Fleet.closed = True


def _run(monkeypatch: pytest.MonkeyPatch, body: Callable[[Any], object]) -> int:
    monkeypatch.setattr(qf_client.script, "Fleet", _Fleet)
    _Fleet.closed = False
    code = run_script(body, timeout=1.0)
    assert _Fleet.closed
    return code


def test_run_script_makes_the_exit_code_and_says_the_error(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    assert _run(monkeypatch, lambda fleet: fleet.options) == 0

    def refused(fleet: Any) -> None:
        raise GoalRefused("formation 1 go_to", Outcome(Ending.REFUSED, "refused: geofence"),
                          "geofence")

    assert _run(monkeypatch, refused) == 1
    assert "formation 1 go_to refused: geofence" in capsys.readouterr().err

    def interrupted(fleet: Any) -> None:
        raise KeyboardInterrupt

    assert _run(monkeypatch, interrupted) == 130
