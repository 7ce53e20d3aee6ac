"""Thermal model file, dynamic fit, observer and heating cap (tentacle_model.thermal)."""

import json

import numpy as np
import pytest

from tentacle_model.thermal_identification import fit_thermal_dynamics, pickup_from_probes
from tentacle_model.thermal import (DEFAULT_THERMAL_MODEL, PickupDrive, ThermalModel,
                                    ThermalModelError, ThermalRecord,
                                    pickup_drive_a, running_mean, simulate_temperature,
                                    smooth_temperature)

TRUE = ThermalModel(a_w_per_k_m=0.1, b_w_per_k=0.03, ambient_c=22.0, rmse_c=0.0, points=0,
                    heat_capacity_j_k=0.5, sensor_time_constant_s=1.2, sensor_average_s=2.5,
                    latent_heat_capacity_j_k=0.4)


def test_shipped_model_loads_and_round_trips(tmp_path):
    model = ThermalModel.load(DEFAULT_THERMAL_MODEL)
    assert model.has_dynamics and model.heat_capacity_j_k > 0
    model.save(tmp_path / "t.json", ["a bag"])
    assert ThermalModel.load(tmp_path / "t.json") == model


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.update(version=1), "version 1"),
    (lambda d: d.pop("heat_capacity_j_k"), "'heat_capacity_j_k' is missing"),
    (lambda d: d.update(heat_capacity_j_k=-1.0), "heat_capacity_j_k > 0"),
    (lambda d: d.update(format="other"), "not a tentacle-thermal file"),
    (lambda d: d.pop("pickup_c_per_a"), "'pickup_c_per_a' is missing"),
    (lambda d: d.update(pickup_time_constant_s=0.0), "pickup_time_constant_s > 0"),
])
def test_bad_model_files_are_refused_with_file_and_field(tmp_path, edit, message):
    data = json.loads(DEFAULT_THERMAL_MODEL.read_text())
    edit(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ThermalModelError, match=message) as error:
        ThermalModel.load(path)
    assert "bad.json" in str(error.value)


def test_a_version_2_file_reads_as_a_model_without_pickup(tmp_path):
    data = json.loads(DEFAULT_THERMAL_MODEL.read_text())
    assert data["pickup_c_per_a"] > 0.0  # the shipped bench model has one
    data["version"] = 2
    for name in ("pickup_c_per_a", "pickup_time_constant_s"):
        data.pop(name)
    path = tmp_path / "v2.json"
    path.write_text(json.dumps(data))
    assert ThermalModel.load(path).pickup_c_per_a == 0.0


def test_running_mean_matches_a_window_average():
    values = np.arange(10.0)
    assert running_mean(values, 3)[-1] == pytest.approx(np.mean(values[-3:]))
    assert running_mean(values, 3)[0] == 0.0 and running_mean(values,
                                                              1).tolist() == values.tolist()


def test_dynamic_fit_recovers_capacities_and_lag():
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 600.0, 0.1)
    duty = np.repeat(rng.choice([0.0, 0.05, 0.1, 0.3], size=t.size // 150 + 1), 150)[: t.size]
    power = duty * 15.0
    length = np.full_like(t, 0.06)
    _, sensed = simulate_temperature(TRUE, power, length, np.full_like(t, 0.1), 22.0)
    steady = ThermalModel(TRUE.a_w_per_k_m, TRUE.b_w_per_k, TRUE.ambient_c, 0.0, 0)
    fitted = fit_thermal_dynamics(steady,
                                  [ThermalRecord(t, power, length,
                                                 sensed + rng.normal(0, 0.1, t.size))],
                                  sensor_average_s=2.5)
    assert fitted.heat_capacity_j_k == pytest.approx(0.5, rel=0.1)
    assert fitted.latent_heat_capacity_j_k == pytest.approx(0.4, rel=0.2)
    assert fitted.sensor_time_constant_s == pytest.approx(1.2, rel=0.2)
    assert fitted.dynamic_rmse_c < 0.2


def synthetic_pulses(seconds: float = 300.0,
                     step_s: float = 0.025) -> tuple[ThermalRecord, np.ndarray]:
    """40 Hz samples of TRUE's wire under short strong pulses, and its (noisy) thermocouple."""
    rng = np.random.default_rng(3)
    t = np.arange(0.0, seconds, step_s)
    duty = np.repeat(rng.choice([0.0, 0.0, 0.1, 0.6], size=t.size // 120 + 1),
                     120)[: t.size]  # 3 s holds
    power = duty * 15.0
    length = np.full_like(t, 0.06)
    wire, sensed = simulate_temperature(TRUE, power, length, np.full_like(t, step_s), 22.0)
    return ThermalRecord(t, power, length, sensed + rng.normal(0.0, 0.05, t.size)), wire


def test_the_smoother_recovers_the_wire_behind_a_lagging_averaged_thermocouple():
    record, wire = synthetic_pulses()
    estimate = smooth_temperature(TRUE, record)
    assert estimate.shape == wire.shape
    thermocouple_rmse = float(np.sqrt(np.mean((record.thermocouple_c - wire) ** 2)))
    smoothed_rmse = float(np.sqrt(np.mean((estimate - wire) ** 2)))
    assert thermocouple_rmse > 5.0  # the pulses outrun the sensor by far
    assert smoothed_rmse < 0.1 * thermocouple_rmse
    # A model that is wrong by 20 % in its capacity still beats the reading by far: the readings
    # correct it.
    off = ThermalModel(**{**TRUE.__dict__, "heat_capacity_j_k": 0.6})
    assert float(np.sqrt(np.mean((smooth_temperature(off,
                                                     record)
                                  - wire) ** 2))) < 0.3 * thermocouple_rmse


def test_the_smoother_refuses_what_it_cannot_use():
    record, _ = synthetic_pulses(seconds=10.0)
    with pytest.raises(ThermalModelError, match="heat_capacity_j_k"):
        smooth_temperature(ThermalModel(0.1, 0.03, 22.0, 0.0, 0), record)
    short = ThermalRecord(record.t_s[:3], record.power_w[:3], record.length_m[:3],
                          record.thermocouple_c[:3])
    with pytest.raises(ThermalModelError, match="too short"):
        smooth_temperature(TRUE, short)
    # the firmware's lost or frozen flag: a NaN temperature in the bag
    flagged = record.thermocouple_c.copy()
    flagged[100:140] = np.nan
    lost = ThermalRecord(record.t_s, record.power_w, record.length_m, flagged)
    with pytest.raises(ThermalModelError, match=r"40 of \d+ samples have no valid thermocouple"):
        smooth_temperature(TRUE, lost)


PICKUP = ThermalModel(**{**TRUE.__dict__, "pickup_c_per_a": 0.3, "pickup_time_constant_s": 10.0})


def test_the_pickup_drive_is_the_on_current_while_the_pwm_switches():
    t = np.arange(0.0, 60.0, 0.025)
    duty = np.where((t > 5.0) & (t < 40.0), 0.2, 0.0)
    current = duty * 3.3  # the firmware's mean of an on/off current
    drive = pickup_drive_a(duty, current, t)
    assert np.all(drive[duty == 0.0] == 0.0)
    assert drive[(t > 6.0) & (t < 40.0)] == pytest.approx(3.3)
    live = PickupDrive()
    assert live.update(0.1, 0.0, 0.025) == 0.0  # no on-current known yet: no drive
    assert live.update(0.1, float("nan"), 0.025) == 0.0


def test_the_smoother_takes_the_pwm_pickup_off_the_readings():
    rng = np.random.default_rng(5)
    step = 0.025
    t = np.arange(0.0, 400.0, step)
    duty = np.repeat(rng.choice([0.0, 0.02, 0.1, 0.3], size=t.size // 800 + 1),
                     800)[: t.size]  # 20 s holds
    on_current = 3.3
    power, length = duty * 15.0, np.full_like(t, 0.06)
    drive = pickup_drive_a(duty, duty * on_current, t)
    wire, sensed = simulate_temperature(PICKUP, power, length, np.full_like(t, step), 22.0,
                                        pickup_drive_a=drive)
    record = ThermalRecord(t, power, length, sensed + rng.normal(0.0, 0.05, t.size), drive)
    switching = duty > 0.0
    aware = smooth_temperature(PICKUP, record) - wire
    blind = smooth_temperature(TRUE, record) - wire  # the same model, taking the pickup for heat
    assert abs(float(np.mean(blind[switching]))) > 0.5  # 0.3 degC/A of 3.3 A is there to take off
    assert abs(float(np.mean(aware[switching]))) < 0.15
    assert float(np.sqrt(np.mean(aware ** 2))) < 0.5 * float(np.sqrt(np.mean(blind ** 2)))
    with pytest.raises(ThermalModelError, match="no duty and current"):
        smooth_temperature(PICKUP, ThermalRecord(t, power, length, record.thermocouple_c))


def test_probes_measure_the_pickup_and_a_record_without_them_gives_none():
    # steady_states rows (U, I, strain, T, duty): rest, probe at 0.1 %, rest, probe; the wire's
    # warming at the probe is E.8's (0.1 % of 13 W over G), the pickup 0.3 degC/A of 3.3 A.
    model = ThermalModel(0.0, 0.04, 22.0, 0.0, 0)
    warming = 0.001 * 13.2 / 0.04
    rows = np.array([(4.0, 0.0, 1.6, 22.0, 0.0), (4.0, 0.0033, 1.6, 22.0 + warming + 0.99, 0.001),
                     (4.0, 0.0, 1.6, 22.1, 0.0), (4.0, 0.0033, 1.6, 22.1 + warming + 0.99, 0.001)])
    pickup, probes = pickup_from_probes(rows, model)
    assert probes == 2 and pickup == pytest.approx(0.3, rel=0.02)
    assert pickup_from_probes(rows[[0, 2]], model) == (0.0, 0)  # rests only
