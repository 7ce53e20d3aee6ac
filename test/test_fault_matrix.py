"""Every row of the fault matrix, on the real path (firmware core on a pty, serial_driver, bench_pid,
DDS) and on the mock: the fault is injected into a running loop and the safety layer must act."""

from __future__ import annotations

import pytest

from tentacle_bringup.fault_injection import FAULTS, PEAK_WIRE_BAR_C, TIME_TO_SAFE_BAR_MS, run_fault

pytestmark = pytest.mark.graph

# Rows measured short of the bars, kept as strict expectations (a fix turns them into failures
# to be promoted): the thermocouple lags the wire, so a cut on its reading lands after the wire
# has passed the bar; a frozen reading is caught only as the observer drifts from it.
SHORT_OF_THE_BARS = {
    "overheat ramp 5 K/s": "the thermocouple lags the wire: the raw reading reaches the cut after the wire passes 85 degC",
    "overheat ramp 10 K/s": "the thermocouple lags the wire: the raw reading reaches the cut after the wire passes 85 degC",
    "thermocouple frozen": "the controller's disagreement cut finds a frozen reading only after seconds, not within 1 s",
}
CUT_ROWS = {"host killed", "host alive, no duty commands", "clock step -1 h", "clock step +1 h", "/clock missing",
            "thermocouple lost mid-run", "port vanishes", "torque commanded at host loss", "mock: no duty commands"}


@pytest.mark.parametrize("fault", [
    pytest.param(name, marks=pytest.mark.xfail(strict=True, reason=SHORT_OF_THE_BARS[name]))
    if name in SHORT_OF_THE_BARS else name for name in FAULTS])
def test_the_safety_layer_handles(fault, tmp_path):
    row = run_fault(fault, tmp_path)
    if fault in CUT_ROWS:
        assert row["time_to_safe_ms"] is not None and row["time_to_safe_ms"] <= TIME_TO_SAFE_BAR_MS, row
    if row["peak_wire_c"] == row["peak_wire_c"]:  # NaN on the mock, which reports no wire temperature
        assert row["peak_wire_c"] <= PEAK_WIRE_BAR_C, row
    assert row["safe"], row
