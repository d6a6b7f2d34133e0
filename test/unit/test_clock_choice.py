"""``run_mission.py --clock auto|wall|lockstep``: the decision from given figures, the
start-up measurement, and what ``prepare`` makes of them."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import pytest

from qf_bringup import calibration, session
from qf_bringup.clock_choice import (
    HEADROOM,
    MESSAGES_PER_STEP,
    ClockChoice,
    FleetLoad,
    MachineFigures,
    RunClock,
    choose_clock,
    wall_warning,
)
from qf_mission import load_mission

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "missions" / "paper_scenario.yaml"
SHORT = ROOT / "missions" / "test_formation1_short.yaml"
DOMAIN_ID = 111
"""Private ROS domain of the loopback (run_mission.py picks 1-100)."""

# this machine, quiet: 55 µs of maths and 26 µs a message (docs/performance.md)
QUIET = MachineFigures(maths_per_step=55e-6, per_message=26e-6, cores=2, cpu_share=1.0,
                       load=0.2, machine_cores=2)
PAPER_LOAD = FleetLoad(7, 100.0, "per-formation")


def slower(figures: MachineFigures, factor: float) -> MachineFigures:
    return dataclasses.replace(figures, maths_per_step=factor * figures.maths_per_step,
                               per_message=factor * figures.per_message)


def test_the_need_is_quadcopters_times_rate_times_the_cost_of_a_period() -> None:
    per_step = 55e-6 + MESSAGES_PER_STEP * 26e-6
    assert QUIET.per_step == pytest.approx(per_step)
    assert PAPER_LOAD.need(QUIET) == pytest.approx(7 * 100.0 * per_step)
    assert FleetLoad(7, 100.0, "per-node").need(QUIET) > PAPER_LOAD.need(QUIET)
    assert QUIET.budget == pytest.approx(HEADROOM * 2 * 0.9)


@pytest.mark.parametrize(("share", "load", "free"), [
    (1.0, 0.0, 1.0), (0.5, 0.0, 0.5), (1.0, 1.0, 0.5), (0.4, 1.0, 0.4), (1.0, 5.0, 0.0)])
def test_free_is_the_lesser_of_the_measured_share_and_what_the_load_leaves(
        share: float, load: float, free: float) -> None:
    assert dataclasses.replace(QUIET, cpu_share=share, load=load).free == pytest.approx(free)


def test_auto_flies_the_wall_clock_where_the_machine_holds_the_rates() -> None:
    choice = choose_clock(RunClock.AUTO, QUIET, PAPER_LOAD)
    assert choice.clock == RunClock.WALL and choice.holds
    assert choice.reason.startswith("wall: this machine holds the rates: 7 quadcopters at "
                                    "100 Hz need an estimated 1.")
    assert "per-formation layout" in choice.reason
    assert "0.2 other threads runnable on 2 cores" in choice.reason
    assert wall_warning(choice) is None


def test_auto_flies_lockstep_on_a_machine_four_and_a_half_times_slower() -> None:
    choice = choose_clock(RunClock.AUTO, slower(QUIET, 4.5), PAPER_LOAD)
    assert choice.clock == RunClock.LOCKSTEP and choice.holds is False
    assert choice.reason.startswith("lockstep: this machine cannot hold the rates on the wall "
                                    "clock: 7 quadcopters at 100 Hz need an estimated 5.")


def test_a_cpu_hog_on_the_only_core_sends_auto_to_lockstep() -> None:
    pinned = dataclasses.replace(QUIET, cores=1, cpu_share=0.5, load=1.2)  # the hog and more
    choice = choose_clock(RunClock.AUTO, pinned, FleetLoad(3, 100.0, "per-formation"))
    assert choice.clock == RunClock.LOCKSTEP
    assert "1 core x 70 % headroom x 40 % free: the measurement got 50 % of its core" in (
        choice.reason)


def test_a_forced_wall_clock_the_machine_cannot_hold_is_flown_with_a_warning() -> None:
    choice = choose_clock(RunClock.WALL, slower(QUIET, 4.5), PAPER_LOAD)
    assert choice.clock == RunClock.WALL and choice.reason.startswith("as requested; 7 ")
    warning = wall_warning(choice)
    assert warning is not None and warning.startswith(
        "warning: --clock wall on a machine that cannot hold the rates: 7 quadcopters")
    for advice in ("--clock lockstep", "a smaller fleet", "fewer processes", "overrun"):
        assert advice in warning
    assert wall_warning(choose_clock(RunClock.WALL, QUIET, PAPER_LOAD)) is None


def test_lockstep_is_not_measured_and_auto_needs_a_measurement() -> None:
    choice = choose_clock(RunClock.LOCKSTEP, None, None)
    assert (choice.clock, choice.reason, choice.measurement()) == (
        RunClock.LOCKSTEP, "as requested", {})
    with pytest.raises(ValueError, match="needs a measurement"):
        choose_clock(RunClock.AUTO, None, None)


def test_the_measurement_goes_to_the_summary_in_ms_and_cores() -> None:
    figures = choose_clock(RunClock.AUTO, QUIET, PAPER_LOAD).measurement()
    assert figures["maths_per_step_ms"] == pytest.approx(0.055)
    assert figures["need_cores"] == pytest.approx(PAPER_LOAD.need(QUIET))
    assert figures["budget_cores"] == pytest.approx(QUIET.budget)
    assert set(figures) >= {"per_message_ms", "cores", "cpu_share", "runnable_others"}


def test_the_machine_is_measured_in_about_a_second() -> None:
    figures = calibration.measure(load_mission(SHORT), DOMAIN_ID)
    assert 0.0 < figures.maths_per_step < 0.01 and 0.0 < figures.per_message < 0.01
    assert 0.0 < figures.cpu_share <= 1.0 and figures.cores >= 1 and figures.load >= 0.0
    without = calibration.measure(load_mission(SHORT), DOMAIN_ID, messages=False)
    assert without.per_message == pytest.approx(
        calibration.MESSAGE_PER_MATHS * without.maths_per_step)


def parsed(*argv: str) -> argparse.Namespace:
    return session.run_parser("test", ROOT).parse_args(["--mission", str(SHORT), *argv])


def test_prepare_settles_auto_and_says_which_clock_and_why(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(calibration, "measure", lambda *_: slower(QUIET, 20.0))
    args = parsed("--bag-dir", str(tmp_path), "--domain-id", "7")
    assert args.clock == RunClock.AUTO  # the default
    prepared = session.prepare(args, "run_mission")
    assert isinstance(prepared, session.Prepared) and args.clock == "lockstep"
    assert prepared.clock is not None and prepared.clock.requested == RunClock.AUTO
    assert "qf: clock auto -> lockstep: this machine cannot hold" in capsys.readouterr().out


def test_prepare_warns_of_a_forced_wall_clock_the_machine_cannot_hold(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(calibration, "measure", lambda *_: slower(QUIET, 20.0))
    args = parsed("--bag-dir", str(tmp_path), "--domain-id", "7", "--clock", "wall")
    assert isinstance(session.prepare(args, "run_mission"), session.Prepared)
    assert args.clock == "wall"
    assert "run_mission: warning: --clock wall on a machine" in capsys.readouterr().err


def test_auto_with_a_speed_cap_is_lockstep_and_a_failed_measurement_too(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    def broken(*_: object) -> MachineFigures:
        raise RuntimeError("no loopback")

    monkeypatch.setattr(calibration, "measure", broken)
    capped = session.prepare(parsed("--bag-dir", str(tmp_path), "--max-speed", "2"), "rm")
    assert isinstance(capped, session.Prepared) and capped.clock is not None
    assert capped.clock.clock == RunClock.LOCKSTEP and "--max-speed" in capped.clock.reason
    failed = session.prepare(parsed("--bag-dir", str(tmp_path)), "rm")
    assert isinstance(failed, session.Prepared) and isinstance(failed.clock, ClockChoice)
    assert failed.clock.clock == RunClock.LOCKSTEP
    assert "could not be measured (RuntimeError: no loopback)" in failed.clock.reason
