"""The control law and the plant step fly the reference trajectories of the stored runs.

``data/hot_path_reference.npz`` holds closed loops of the agent's and the plant's pure
cores as they were before their hot paths were rewritten for speed
(``hot_path_reference.py``, which also re-writes it). Re-flown with today's code, every
period must agree: the plant's position to 1e-9 m, the agent's Υ and the Υ the plant
integrated to 1e-9 (N, rad/s²), the same periods without control, the same failsafe modes
and the same number of periods with a saturated law, a separation hold or a geofence clamp.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from hot_path_reference import CASES, COUNTS, DATA, run
from numpy.testing import assert_allclose, assert_array_equal

TOLERANCE = 1e-9  # [m] on positions, [N, rad/s²] on Υ


@cache
def stored() -> dict[str, np.ndarray]:
    with np.load(DATA) as data:
        return {key: data[key] for key in data.files}


@cache
def flown(name: str) -> dict[str, np.ndarray]:
    return run(CASES[name])


def reference(name: str, key: str) -> np.ndarray:
    return stored()[f"{name}/{key}"]


@pytest.mark.parametrize("name", list(CASES))
def test_positions_agree_with_the_stored_run_to_a_nanometre(name: str) -> None:
    assert_allclose(flown(name)["position"], reference(name, "position"), rtol=0.0,
                    atol=TOLERANCE)


@pytest.mark.parametrize("name", list(CASES))
def test_the_agent_sends_the_same_control_in_the_same_periods(name: str) -> None:
    control, expected = flown(name)["control"], reference(name, "control")
    assert_array_equal(np.isnan(control), np.isnan(expected))
    assert_allclose(control, expected, rtol=0.0, atol=TOLERANCE, equal_nan=True)


@pytest.mark.parametrize("name", list(CASES))
def test_the_plant_integrates_the_same_control_in_the_same_failsafe_modes(name: str) -> None:
    run_now = flown(name)
    assert_array_equal(run_now["plant_mode"], reference(name, "plant_mode"))
    assert ("applied" in run_now) == (f"{name}/applied" in stored())
    if "applied" in run_now:
        assert_allclose(run_now["applied"], reference(name, "applied"), rtol=0.0,
                        atol=TOLERANCE)


@pytest.mark.parametrize("name", list(CASES))
def test_the_same_guards_act_in_as_many_periods(name: str) -> None:
    assert dict(zip(COUNTS, flown(name)["counts"].tolist())) == dict(
        zip(COUNTS, reference(name, "counts").tolist()))


def test_the_stored_runs_cover_saturation_guards_and_every_failsafe_mode() -> None:
    counts = {name: dict(zip(COUNTS, reference(name, "counts").tolist())) for name in CASES}
    assert counts["saturation"]["saturated"] > 0
    assert counts["servo"]["separation hold"] > 0
    assert counts["model_following_feedforward"]["geofence clamp"] > 0
    assert set(reference("failsafe", "plant_mode").tolist()) == {0, 1, 2}
