"""The run's end waits for agents in overrun to land (qf_bringup.session.OverrunLanding)."""

from __future__ import annotations

import time

import pytest

from qf_agent.settings import AgentSettings
from qf_bringup.session import MARGIN_TO_LAND, OverrunLanding


def test_nothing_in_overrun_in_the_air_ends_the_run_at_once(capsys: pytest.CaptureFixture[str]
                                                            ) -> None:
    assert not OverrunLanding("qf").waits({})
    assert capsys.readouterr().out == ""


def test_an_agent_landing_in_overrun_holds_the_end_for_its_hold_and_descent(
        capsys: pytest.CaptureFixture[str]) -> None:
    landing = OverrunLanding("qf")
    began = time.monotonic()
    assert landing.waits({3: 4.0, 1: 10.0})
    agent = AgentSettings()
    grace = agent.overrun_land_timeout + 10.0 / agent.landing_rate + MARGIN_TO_LAND
    assert landing.until is not None
    assert began + grace <= landing.until <= time.monotonic() + grace
    out = capsys.readouterr().out
    assert "quad1, quad3 in overrun, landing" in out and f"up to {grace:.0f} s" in out
    assert landing.waits({1: 2.0})  # still landing: the deadline stays where it was
    assert capsys.readouterr().out == ""  # said once
    landing.until = time.monotonic() - 1.0
    assert not landing.waits({1: 2.0})  # past the deadline: the run ends anyway


def test_an_agent_that_landed_no_longer_holds_the_end() -> None:
    landing = OverrunLanding("qf")
    assert landing.waits({2: 5.0})
    assert not landing.waits({})
