"""Statistics of message stamps: rates, missed periods, jitter, latency, losses.

Pure numpy, no rclpy: the benchmark reads stamps from bags and ping-pong runs
and hands them here as integer nanoseconds since the epoch.

Missed periods. With a nominal period :math:`T` and consecutive stamps of one
publisher :math:`t_k`, a gap :math:`g_k = t_{k+1} - t_k > 1.5\\,T` counts
:math:`\\operatorname{round}(g_k / T) - 1` missed periods; every gap accounts for
:math:`\\max(1, \\operatorname{round}(g_k / T))` periods. The missed share is the
missed periods over the periods accounted for. Period jitter is
:math:`|g_k - T|`.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]

MISS_FACTOR = 1.5
"""A gap longer than this many nominal periods counts missed periods."""
REAL_TIME_SHARE = 99.9
"""Share of control periods [%] a run must hold to count as real time."""


@dataclass(frozen=True)
class PeriodStats:
    """How regularly one publisher (or several, pooled) kept its period.

    :ivar samples: stamps seen.
    :ivar rate_hz: achieved rate, (samples - 1) / span [Hz]; mean over publishers when pooled.
    :ivar periods: nominal periods the gaps account for.
    :ivar missed: periods missed (gaps over :data:`MISS_FACTOR` periods).
    :ivar jitter_p99_ms: 99th percentile of ``|gap - period|`` [ms].
    """

    samples: int
    rate_hz: float
    periods: int
    missed: int
    jitter_p99_ms: float

    @property
    def missed_pct(self) -> float:
        """Missed periods over the periods accounted for [%] (NaN without any)."""
        return 100.0 * self.missed / self.periods if self.periods else float("nan")

    @property
    def held_pct(self) -> float:
        """Periods held [%]: 100 - :attr:`missed_pct`."""
        return 100.0 - self.missed_pct


def _gaps_in_periods(stamps_ns: IntArray, period_s: float) -> tuple[FloatArray, IntArray]:
    if period_s <= 0:
        raise ValueError(f"period: expected > 0 s, found {period_s!r}")
    gaps = np.diff(np.sort(np.asarray(stamps_ns, dtype=np.int64))).astype(np.float64) * 1e-9
    counted = np.maximum(1, np.rint(gaps / period_s)).astype(np.int64)
    return gaps, counted


def period_stats(stamps_ns: IntArray, period_s: float) -> PeriodStats:
    """Rate, missed periods and jitter of one publisher's stamps.

    :param stamps_ns: stamps [ns], any order (they are sorted).
    :param period_s: nominal period [s].
    :raises ValueError: for a period <= 0.
    """
    gaps, counted = _gaps_in_periods(stamps_ns, period_s)
    n = len(stamps_ns)
    if n < 2:
        return PeriodStats(n, float("nan"), 0, 0, float("nan"))
    missed = int(np.sum(np.where(gaps > MISS_FACTOR * period_s, counted - 1, 0)))
    span = float(np.sum(gaps))
    rate = (n - 1) / span if span > 0 else float("nan")
    jitter = float(np.percentile(np.abs(gaps - period_s), 99)) * 1e3
    return PeriodStats(n, rate, int(np.sum(counted)), missed, jitter)


def pooled_period_stats(streams: Iterable[IntArray], period_s: float) -> PeriodStats:
    """:func:`period_stats` over several publishers: periods and misses summed,
    jitter over all gaps, rate the mean of the publishers' rates."""
    samples = periods = missed = 0
    rates: list[float] = []
    jitters: list[FloatArray] = []
    for stamps in streams:
        one = period_stats(stamps, period_s)
        samples, periods = samples + one.samples, periods + one.periods
        missed += one.missed
        if one.samples >= 2:
            rates.append(one.rate_hz)
            gaps, _ = _gaps_in_periods(stamps, period_s)
            jitters.append(np.abs(gaps - period_s))
    if not rates:
        return PeriodStats(samples, float("nan"), 0, 0, float("nan"))
    jitter = float(np.percentile(np.concatenate(jitters), 99)) * 1e3
    return PeriodStats(samples, float(np.mean(rates)), periods, missed, jitter)


def pair_latency(odom_stamp_ns: IntArray, control_stamp_ns: IntArray,
                 control_receive_ns: IntArray) -> IntArray:
    """Control-path latency: each control's receive time minus the stamp of the
    odometry it was computed from, the latest odometry stamped at or before the
    control's own stamp.

    :param odom_stamp_ns: odometry header stamps [ns].
    :param control_stamp_ns: control header stamps [ns], (M,).
    :param control_receive_ns: receive times of those controls [ns], (M,).
    :return: latencies [ns] of the controls that have such an odometry, in input order.
    :raises ValueError: when the control arrays differ in length.
    """
    stamps = np.asarray(control_stamp_ns, dtype=np.int64)
    received = np.asarray(control_receive_ns, dtype=np.int64)
    if stamps.shape != received.shape:
        raise ValueError(f"control stamps and receive times: expected equal shapes but found "
                         f"{stamps.shape} and {received.shape}")
    odom = np.sort(np.asarray(odom_stamp_ns, dtype=np.int64))
    index = np.searchsorted(odom, stamps, side="right") - 1
    paired = index >= 0
    return np.asarray(received[paired] - odom[index[paired]], dtype=np.int64)


def percentiles_ms(values_ns: IntArray | FloatArray,
                   qs: Sequence[float] = (50.0, 99.0)) -> list[float]:
    """Percentiles of nanosecond values, in ms (NaN for no values)."""
    if len(values_ns) == 0:
        return [float("nan") for _ in qs]
    return [float(v) * 1e-6 for v in np.percentile(np.asarray(values_ns, dtype=np.float64), qs)]


def within(stamps_ns: IntArray, start_ns: int, end_ns: int) -> IntArray:
    """The stamps in ``[start_ns, end_ns]``."""
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    return stamps[(stamps >= start_ns) & (stamps <= end_ns)]


def sequence_counts(seqs: Iterable[int]) -> tuple[int, int]:
    """(published, recorded) of one publisher's consecutive sequence numbers.

    Published is known exactly between the first and the last number recorded:
    ``last - first + 1``; recorded counts the distinct numbers (a duplicate is
    not a second message).
    """
    unique = np.unique(np.fromiter(seqs, dtype=np.int64))
    if len(unique) == 0:
        return 0, 0
    return int(unique[-1] - unique[0] + 1), len(unique)


def ratio(value: float, baseline: float) -> float:
    """``value / baseline``; NaN when either is not finite or the baseline is 0."""
    if not (np.isfinite(value) and np.isfinite(baseline)) or baseline == 0:
        return float("nan")
    return float(value / baseline)
