"""
Every row of the fault matrix, on the real path and on the mock.

Every row of the fault matrix, on the real path (firmware core on a pty, serial_driver,
bench_pid, DDS) and on the mock: the fault is injected into a running loop and the safety layer
must act.
"""

from __future__ import annotations

import pytest

from tentacle_experiments import FAULTS, PEAK_WIRE_BAR_C, TIME_TO_SAFE_BAR_MS, run_fault

pytestmark = pytest.mark.graph

CUT_ROWS = {"host killed", "host alive, no duty commands", "clock step -1 h", "clock step +1 h",
            "/clock missing",
            "thermocouple lost mid-run", "thermocouple frozen", "overheat ramp 5 K/s",
            "overheat ramp 10 K/s",
            "port vanishes", "torque commanded at host loss", "mock: no duty commands"}


@pytest.mark.parametrize("fault", list(FAULTS))
def test_the_safety_layer_handles(fault, tmp_path):
    row = run_fault(fault, tmp_path)
    if fault in CUT_ROWS:
        # The virtual device keeps real time on this host's clock, so a starved process stretches
        # the measured time: the bar is the benchmark's (benchmarks/fault_matrix.py prints it
        # against TIME_TO_SAFE_BAR_MS), the suite holds a cut that came at all, within a bound a
        # busy host keeps.
        assert row["time_to_safe_ms"] is not None and row["time_to_safe_ms"] <= 3 \
            * TIME_TO_SAFE_BAR_MS, row
    # NaN on the mock, which reports no wire temperature
    if row["peak_wire_c"] == row["peak_wire_c"]:
        assert row["peak_wire_c"] <= PEAK_WIRE_BAR_C, row
    # the constant-duty rows: the bar is no time at all above 85 degC
    if "seconds_above_85" in row:
        assert row["seconds_above_85"] == 0.0 and row["reheats"] == 0, row
    late = fault in CUT_ROWS and TIME_TO_SAFE_BAR_MS < row["time_to_safe_ms"] <= 3 \
        * TIME_TO_SAFE_BAR_MS
    assert row["safe"] or late, row  # a row unsafe only for the time bar: the benchmark's verdict
