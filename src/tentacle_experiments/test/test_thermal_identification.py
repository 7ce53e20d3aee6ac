"""
``identify-thermal`` on a recorded thermal-pulses bag.

``identify-thermal`` on a recorded thermal-pulses bag: its probes measure the thermocouple's
PWM pickup the virtual bench's sensor carries (App. D), and the model file keeps it.
"""

from __future__ import annotations

import pytest

from tentacle_experiments import main
from tentacle_experiments import run_experiment
from tentacle_model.bench import load_bench_params
from tentacle_model.thermal import ThermalModel


def test_the_pulses_probes_measure_the_pickup_the_plant_has(tmp_path, capsys):
    params = load_bench_params(load_n=2.5)
    bag = run_experiment("thermal-pulses", params, tmp_path / "pulses").bag
    out = tmp_path / "thermal.json"
    assert main(["identify-thermal", str(bag), "--out", str(out)]) == 0
    assert "PWM pickup" in capsys.readouterr().err
    model = ThermalModel.load(out)
    # The plant's pickup, read from its parameters only to judge the fit: 0.3 degC/A (bench.yaml).
    assert model.pickup_c_per_a == pytest.approx(params.sensors.thermocouple_drift_bias_c_per_a,
                                                 rel=0.35)
    assert model.pickup_time_constant_s > 0.0
