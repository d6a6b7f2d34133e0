"""A plant refuses NaN, infinite, absurd and misaddressed controls, and counts them."""

from __future__ import annotations

import math

import pytest

from qf_model import QuadcopterParameters
from qf_plant_sim.control_gate import ABSURD_FACTOR, ControlGate

PARAMS = QuadcopterParameters(mass=2.0)
FRAME = "quad3/base_link"
MAX_THRUST = float(PARAMS.max_thrust or 0.0)  # [N]


def gate() -> ControlGate:
    return ControlGate(3, PARAMS)


def test_a_control_within_or_a_little_beyond_the_limits_is_taken() -> None:
    g = gate()
    assert g.check([1.0, 0.1, -0.2, 0.3], FRAME) is None
    # beyond the actuator limit but not absurd: the plant saturates it, as a real motor
    assert g.check([2 * MAX_THRUST, 0.0, 0.0, 2 * PARAMS.max_angular_acceleration], FRAME) is None
    assert g.total == 0


@pytest.mark.parametrize("control, kind, words", [
    ([math.nan, 0.0, 0.0, 0.0], "not finite", "not finite"),
    ([0.0, math.inf, 0.0, 0.0], "not finite", "not finite"),
    ([0.0, 0.0, -math.inf, 0.0], "not finite", "not finite"),
    ([ABSURD_FACTOR * MAX_THRUST * 1.01, 0.0, 0.0, 0.0], "absurd", "thrust"),
    ([-1e12, 0.0, 0.0, 0.0], "absurd", "thrust"),
    ([0.0, 0.0, 0.0, 1e9], "absurd", "torques"),
])
def test_a_bad_control_is_refused_with_its_kind_and_reason(control: list[float], kind: str,
                                                           words: str) -> None:
    g = gate()
    refusal = g.check(control, FRAME)
    assert refusal is not None and refusal.kind == kind and words in refusal.reason
    assert refusal.count == 1 and g.counts[kind] == 1


@pytest.mark.parametrize("frame", ["quad4/base_link", "", "world", "quad3"])
def test_a_control_for_another_quadcopter_or_nobody_is_refused(frame: str) -> None:
    refusal = gate().check([0.0, 0.0, 0.0, 0.0], frame)
    assert refusal is not None and refusal.kind == "wrong agent"
    assert repr(frame) in refusal.reason and FRAME in refusal.reason


def test_refusals_are_counted_across_kinds() -> None:
    g = gate()
    g.check([math.nan] * 4, FRAME)
    g.check([0.0] * 4, "quad1/base_link")
    last = g.check([1e9, 0.0, 0.0, 0.0], FRAME)
    assert g.check([0.0] * 4, FRAME) is None
    assert last is not None and last.count == 3 == g.total
    assert dict(g.counts) == {"not finite": 1, "wrong agent": 1, "absurd": 1}
