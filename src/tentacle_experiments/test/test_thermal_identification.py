"""
``identify-thermal`` on a recorded thermal-pulses bag.

``identify-thermal`` on a recorded thermal-pulses bag: its probes measure the thermocouple's
PWM pickup the virtual bench's sensor carries (App. D), and the model file keeps it. The current
sensor's zero offset (fig. 2.17b), which a 0.1 % probe's current is smaller than, is measured on
the bag's holds at duty 0 and taken off first.
"""

from __future__ import annotations

import re
from dataclasses import replace

import pytest

from tentacle_experiments import main
from tentacle_experiments import run_experiment
from tentacle_model.bench import load_bench_params
from tentacle_model.thermal import ThermalModel


@pytest.mark.parametrize("offset_scale", [1.0, 10.0])
def test_the_pulses_probes_measure_the_pickup_the_plant_has(tmp_path, capsys, offset_scale):
    params = load_bench_params(load_n=2.5)
    # x10: a sensor ten times further off zero than the thesis's; its probes' readings are then
    # mostly offset, and the pickup holds only if the offset is measured and taken off.
    offset_a = params.sensors.current_offset_a * offset_scale
    params = replace(params, sensors=replace(params.sensors, current_offset_a=offset_a))
    bag = run_experiment("thermal-pulses", params, tmp_path / "pulses").bag
    out = tmp_path / "thermal.json"
    assert main(["identify-thermal", str(bag), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "PWM pickup" in err
    measured = re.search(r"the current sensor reads ([+-][\d.]+) mA at 0 A", err)
    assert measured and float(measured.group(1)) == pytest.approx(offset_a * 1e3, abs=0.5), err
    model = ThermalModel.load(out)
    # The plant's pickup, read from its parameters only to judge the fit: 0.3 degC/A (bench.yaml).
    assert model.pickup_c_per_a == pytest.approx(params.sensors.thermocouple_drift_bias_c_per_a,
                                                 rel=0.35)
    assert model.pickup_time_constant_s > 0.0
