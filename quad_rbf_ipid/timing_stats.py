"""Bounded-memory timing statistics for long runs (jitter, latency).

A fixed histogram of 1 µs bins up to ``max_us`` (beyond that, an overflow
count and the exact maximum), so a run of hours keeps the same memory as a
run of seconds.  Percentiles are exact to the bin width (1 µs).
"""

from __future__ import annotations

from array import array


class DurationHistogram:
    """Histogram of durations given in nanoseconds; percentiles in microseconds."""

    def __init__(self, max_us: int = 100_000) -> None:
        self.bins = array("q", bytes(8 * (max_us + 1)))
        self.max_us = max_us
        self.count = 0
        self.overflow = 0
        self.total_ns = 0
        self.max_ns = 0

    def add(self, ns: int) -> None:
        us = ns // 1000
        if us > self.max_us:
            self.overflow += 1
        else:
            self.bins[us if us >= 0 else 0] += 1
        self.count += 1
        self.total_ns += ns
        if ns > self.max_ns:
            self.max_ns = ns

    def percentile_us(self, q: float) -> float | None:
        """Upper edge [µs] of the bin holding the q-quantile (the maximum if it overflowed)."""
        if not self.count:
            return None
        rank = min(self.count - 1, int(q * (self.count - 1) + 0.5))
        seen = 0
        for us, n in enumerate(self.bins):
            seen += n
            if seen > rank:
                return float(us)
        return self.max_ns / 1e3

    def summary(self) -> dict[str, float | None]:
        """p50 / p99 / max / mean [µs]."""
        if not self.count:
            return {"p50_us": None, "p99_us": None, "max_us": None, "mean_us": None}
        return {"p50_us": self.percentile_us(0.5), "p99_us": self.percentile_us(0.99),
                "max_us": self.max_ns / 1e3, "mean_us": self.total_ns / self.count / 1e3}
