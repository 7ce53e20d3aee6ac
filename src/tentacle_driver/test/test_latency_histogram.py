"""The drivers' whole-run latency histogram against numpy's percentiles."""

from __future__ import annotations

import numpy as np
import pytest

from tentacle_driver.latency import LatencyHistogram


def test_percentiles_are_within_one_bin_above_the_exact_ones_and_overflow_is_kept():
    rng = np.random.default_rng(3)
    latencies = rng.gamma(4.0, 0.0004, 20_000)  # ~1.6 ms median, a long tail
    histogram = LatencyHistogram()
    for value in latencies:
        histogram.add(float(value))
    exact = np.percentile(latencies, [50, 99]) * 1e3
    binned = histogram.percentiles_ms(50, 99)
    for got, want in zip(binned, exact):
        assert want - 1e-9 <= got <= want + LatencyHistogram.BIN_S * 1e3 + 1e-9
    histogram.add(5.0)  # a 5 s stall lands in the last bin, counted, not dropped
    assert histogram.samples == len(latencies) + 1
    assert histogram.percentiles_ms(100)[0] == pytest.approx(100.01)
    assert histogram.max_s == 5.0  # the maximum is exact
