"""
A run's latencies, kept cheaply enough for the loop's own process.

A run's latencies, kept cheaply enough for the loop's own process: the mock driver's loop
latency and the serial driver's read-to-publish latency both use it. No ROS here.
"""

from __future__ import annotations

import numpy as np


class LatencyHistogram:
    """
    The loop latencies of a whole run in 10 µs bins up to 100 ms.

    The loop latencies of a whole run in 10 µs bins up to 100 ms (the last bin holds all
    longer ones): O(1) per sample and a cheap percentile, where a window of samples would
    cover only the run's end and cost a sort once a second in the loop's own process.
    Percentiles are the bins' upper edges, so never below the true ones.
    """

    BIN_S = 1e-5

    def __init__(self, top_s: float = 0.1) -> None:
        self.counts = np.zeros(int(round(top_s / self.BIN_S)) + 1, np.int64)
        self.samples = 0
        self.max_s = 0.0  # exact, beyond the top bin too

    def add(self, latency_s: float) -> None:
        self.counts[min(max(int(latency_s / self.BIN_S), 0), len(self.counts) - 1)] += 1
        self.samples += 1
        self.max_s = max(self.max_s, latency_s)

    def percentiles_ms(self, *percents: float) -> list[float]:
        cumulative = np.cumsum(self.counts)
        ranks = np.maximum(np.ceil(np.asarray(percents) / 100.0 * self.samples), 1)
        return ((np.searchsorted(cumulative, ranks) + 1) * self.BIN_S * 1e3).tolist()
