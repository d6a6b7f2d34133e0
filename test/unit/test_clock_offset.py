"""Remote clocks mapped to the receiver's (qf_core.clock_offset) and the gate under skew."""

from __future__ import annotations

import pytest

from qf_core.clock_offset import CLOCK_OFFSET_ENV, ClockOffsets, own_offset
from qf_core.signing import KEY_BYTES, Claim, Gate, Keyring, Signed, Signer
from qf_core.vocabulary import Refusal

STATION = "formation1/ground_station"
SIGNER = Signer(bytes(range(KEY_BYTES)))
KEYRING = Keyring({STATION: SIGNER.public_key})
FIELDS = {"seq": 1}
DELAY = 0.003  # [s] the fastest delivery
PERIOD = 0.05  # [s] 20 Hz commands


def test_the_offset_is_the_skew_plus_the_fastest_delivery() -> None:
    clocks = ClockOffsets(max_offset=5.0, horizon=10.0)
    skew = -2.0  # the sender's clock is 2 s behind: arrival - stamp = 2 s + delay
    for k in range(100):
        stamp = 100.0 + k * PERIOD
        clocks.hear(STATION, stamp, stamp - skew + DELAY + (0.02 if k % 3 else 0.0))
    assert clocks.offset(STATION) == pytest.approx(-skew + DELAY)
    assert clocks.local(STATION, 105.0) == pytest.approx(107.0 + DELAY)


def test_a_late_message_shows_its_age_whatever_the_skew() -> None:
    clocks = ClockOffsets(max_offset=5.0, horizon=10.0)
    for k in range(20):
        clocks.hear(STATION, 50.0 + k * PERIOD, 52.0 + k * PERIOD)  # 2 s skew
    stale, arrival = 50.0, 53.0  # the first command again, 1 s after its own delivery
    clocks.hear(STATION, stale, arrival)  # it cannot lower the minimum
    assert arrival - clocks.local(STATION, stale) == pytest.approx(1.0)


def test_the_window_forgets_old_samples_but_a_silent_sender_keeps_its_estimate() -> None:
    clocks = ClockOffsets(max_offset=5.0, horizon=1.0)
    clocks.hear(STATION, 0.0, 1.0)  # offset 1.0
    clocks.hear(STATION, 0.5, 2.0)  # offset 1.5, the clock stepped
    assert clocks.offset(STATION) == pytest.approx(1.0)
    clocks.hear(STATION, 1.6, 3.1)  # the sample at 1.0 is older than the horizon
    assert clocks.offset(STATION) == pytest.approx(1.5)
    assert clocks.offset("formation2/ground_station") == 0.0  # never heard: no offset


def test_samples_beyond_the_largest_offset_are_not_learnt() -> None:
    clocks = ClockOffsets(max_offset=5.0, horizon=10.0)
    clocks.hear(STATION, 0.0, 6.0)
    assert clocks.offset(STATION) == 0.0
    with pytest.raises(ValueError, match="max_offset"):
        ClockOffsets(max_offset=0.0, horizon=1.0)


def test_the_own_offset_comes_from_the_environment_and_is_checked() -> None:
    assert own_offset({}) == 0.0
    assert own_offset({CLOCK_OFFSET_ENV: "-2"}) == -2.0
    for bad in ("soon", "nan", "99"):
        with pytest.raises(ValueError, match=CLOCK_OFFSET_ENV):
            own_offset({CLOCK_OFFSET_ENV: bad})


def _command(seq: int, stamp: float, station: str = STATION) -> Signed:
    return Signed(station, "K", FIELDS, SIGNER.sign("K", FIELDS), Claim(station, 1, seq, stamp))


@pytest.mark.parametrize("skew", [-2.0, 2.0])
def test_the_gate_admits_fresh_commands_of_a_skewed_station_and_refuses_a_late_replay(
        skew: float) -> None:
    gate = Gate(KEYRING, 2.0)
    for seq in range(1, 41):  # 2 s of commands from a station whose clock is skewed
        stamp = 100.0 + seq * PERIOD
        assert gate.admit(_command(seq, stamp + skew), stamp + DELAY, "uplink") is None
    # a command of seq 41, held back 3 s by whoever captured it
    now = 100.0 + 41 * PERIOD + 3.0
    assert gate.admit(_command(41, 100.0 + 41 * PERIOD + skew), now, "uplink") == \
        Refusal.OUT_OF_WINDOW
    assert gate.local(STATION, 101.0 + skew) == pytest.approx(101.0 + DELAY)
