"""Cumulative service curves: how many bytes a link can have sent by time t, and the inverse.

A FIFO serializer over a curve C(t) is closed form: a message of B bytes that starts service when
the curve stands at S finishes at C^-1(S + B). If the link was idle, the opportunities before the
arrival were wasted and S restarts at C(arrival). So a 0.5 MB keyframe costs one computation,
not one event per packet, whatever the trace.
"""

from collections.abc import Sequence
from typing import Protocol

import numpy as np

MAHIMAHI_OPPORTUNITY_BYTES = 1500


class ServiceCurve(Protocol):
    def bytes_by(self, t_s: float) -> float:
        """C(t): bytes the link can have served in [0, t]."""
        ...

    def time_for(self, total_bytes: float) -> float:
        """C^-1(S): the earliest time at which C(t) >= S."""
        ...


class ConstantRate:
    def __init__(self, rate_bytes_per_s: float) -> None:
        if rate_bytes_per_s <= 0:
            raise ValueError(f"rate must be > 0, got {rate_bytes_per_s}")
        self.rate_bytes_per_s = rate_bytes_per_s

    def bytes_by(self, t_s: float) -> float:
        return self.rate_bytes_per_s * t_s

    def time_for(self, total_bytes: float) -> float:
        return total_bytes / self.rate_bytes_per_s


class MahimahiCurve:
    """Delivery opportunities at millisecond timestamps, each for 1500 bytes, looping with period = last."""

    def __init__(self, opportunities_ms: np.ndarray, scale: float = 1.0) -> None:
        opps = np.asarray(opportunities_ms, dtype=np.int64)
        if opps.size == 0 or opps[-1] <= 0:
            raise ValueError("a Mahimahi trace needs at least one opportunity after 0 ms")
        if np.any(np.diff(opps) < 0):
            raise ValueError("Mahimahi timestamps must be non-decreasing")
        self.opportunities_ms = opps
        self.period_ms = int(opps[-1])
        self.bytes_per_opportunity = MAHIMAHI_OPPORTUNITY_BYTES * scale

    @property
    def mean_rate_bytes_per_s(self) -> float:
        return self.opportunities_ms.size * self.bytes_per_opportunity / (self.period_ms / 1000.0)

    def bytes_by(self, t_s: float) -> float:
        # to the nanosecond: time_for returns k / 1000, whose product with 1000 may fall just short of k
        # (1035.888 * 1000 = 1035887.9999999999), which would leave out the opportunity at k itself
        t_ms = round(t_s * 1000.0, 6)
        cycles, rest = divmod(t_ms, self.period_ms)
        count = int(cycles) * self.opportunities_ms.size + int(
            np.searchsorted(self.opportunities_ms, rest, side="right")
        )
        return count * self.bytes_per_opportunity

    def time_for(self, total_bytes: float) -> float:
        if total_bytes <= 0:
            return 0.0
        needed = int(np.ceil(total_bytes / self.bytes_per_opportunity - 1e-9))
        cycles, index = divmod(needed - 1, self.opportunities_ms.size)
        return (cycles * self.period_ms + int(self.opportunities_ms[index])) / 1000.0


class PiecewiseRateCurve:
    """Piecewise-constant throughput (Pensieve `time_s mbps` rows), looping.

    Row i's rate holds from its time to the next row's; the last row holds for the median row
    spacing, and the period ends there.
    """

    def __init__(
        self, times_s: Sequence[float] | np.ndarray, rates_mbps: Sequence[float] | np.ndarray, scale: float = 1.0
    ) -> None:
        t = np.asarray(times_s, dtype=np.float64)
        r = np.asarray(rates_mbps, dtype=np.float64) * scale * 1e6 / 8.0
        if t.size < 2 or np.any(np.diff(t) <= 0) or np.any(r < 0):
            raise ValueError("a throughput trace needs >= 2 rows, increasing times and rates >= 0")
        ends = np.append(t[1:], t[-1] + float(np.median(np.diff(t))))
        self.starts_s = t - t[0]
        self.ends_s = ends - t[0]
        self.rates_bytes_per_s = r
        self.cum_bytes = np.concatenate([[0.0], np.cumsum(r * (self.ends_s - self.starts_s))])
        self.period_s = float(self.ends_s[-1])
        self.period_bytes = float(self.cum_bytes[-1])
        if self.period_bytes <= 0:
            raise ValueError("a throughput trace with zero capacity never delivers")

    @property
    def mean_rate_bytes_per_s(self) -> float:
        return self.period_bytes / self.period_s

    def bytes_by(self, t_s: float) -> float:
        cycles, rest = divmod(t_s, self.period_s)
        i = int(np.searchsorted(self.ends_s, rest, side="right"))
        i = min(i, self.starts_s.size - 1)
        within = self.cum_bytes[i] + self.rates_bytes_per_s[i] * (rest - self.starts_s[i])
        return cycles * self.period_bytes + within

    def time_for(self, total_bytes: float) -> float:
        if total_bytes <= 0:
            return 0.0
        cycles, rest = divmod(total_bytes, self.period_bytes)
        if rest == 0:  # exactly at a period's end
            cycles, rest = cycles - 1, self.period_bytes
        # the segment in which the cumulative bytes reach `rest` (skip zero-rate segments)
        i = int(np.searchsorted(self.cum_bytes, rest, side="left")) - 1
        i = max(i, 0)
        while self.rates_bytes_per_s[i] == 0:
            i += 1
        return cycles * self.period_s + self.starts_s[i] + (rest - self.cum_bytes[i]) / self.rates_bytes_per_s[i]


class OutageCurve:
    """A base curve with off windows: the curve is flat during an outage (nothing is served).

    `windows_s` is an (n, 2) array of disjoint, sorted [start, end) windows. Both directions are
    O(log n): `lost[i]` is the capacity the first i windows took away, and `reached[i]` the value
    of the effective curve when window i begins.
    """

    def __init__(self, base: ServiceCurve, windows_s: np.ndarray) -> None:
        self.base = base
        w = np.asarray(windows_s, dtype=np.float64).reshape(-1, 2)
        self.starts_s = w[:, 0]
        self.ends_s = w[:, 1]
        taken = np.array([base.bytes_by(e) - base.bytes_by(s) for s, e in w], dtype=np.float64)
        self.lost = np.concatenate([[0.0], np.cumsum(taken)])
        self.reached = np.array([base.bytes_by(s) for s in self.starts_s]) - self.lost[:-1]

    def bytes_by(self, t_s: float) -> float:
        i = int(np.searchsorted(self.starts_s, t_s, side="left"))  # windows starting before t
        if i == 0:
            return self.base.bytes_by(t_s)
        if t_s < self.ends_s[i - 1]:  # inside window i-1: flat at its start value
            return float(self.reached[i - 1])
        return self.base.bytes_by(t_s) - float(self.lost[i])

    def time_for(self, total_bytes: float) -> float:
        i = int(np.searchsorted(self.reached, total_bytes, side="left")) - 1  # last window begun before
        if i < 0:
            return self.base.time_for(total_bytes)
        return max(float(self.ends_s[i]), self.base.time_for(total_bytes + float(self.lost[i + 1])))
