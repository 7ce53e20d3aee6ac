"""
The thermal guards on the virtual bench through its firmware.

The thermal guards on the virtual bench through its firmware: the observer leads the
thermocouple, the cap holds the limit.
"""

import math

import numpy as np
import pytest

from tentacle_control.thermal_guards import HeatingCap, ThermalObserver
from tentacle_driver.virtual_firmware import bench_firmware, step_bench
from tentacle_model.bench import BenchPlant, load_bench_params
from tentacle_model.thermal import DEFAULT_THERMAL_MODEL, PickupDrive, ThermalModel


def test_observer_leads_the_thermocouple_on_the_plant():
    """
    The observer leads the thermocouple on the virtual bench.

    On the virtual bench (a different model from the observer's), the estimate is closer to
    the wire than the lagging thermocouple through heating pulses.
    """
    plant = BenchPlant(load_bench_params(None, load_n=2.5))
    firmware = bench_firmware(plant)
    model = ThermalModel.load(DEFAULT_THERMAL_MODEL)
    observer = ThermalObserver(model)
    dt = 0.025
    observer_error, sensor_error = [], []
    for k in range(int(120 / dt)):
        s = step_bench(firmware, 0.4 if (k * dt) % 30 < 3 else 0.05)
        observer.predict(s.battery_v * s.current_a,
                         float(model.length_m(plant.geometry.strain(s.encoder_counts))), dt)
        observer.correct(s.thermocouple_c, dt)
        observer_error.append(observer.estimate_c - plant.temperature_c)
        sensor_error.append(s.thermocouple_c - plant.temperature_c)
    rms = lambda e: float(np.sqrt(np.mean(np.square(e[200:]))))  # noqa: E731
    assert rms(observer_error) < 0.5 * rms(sensor_error)


def test_observer_takes_the_thermocouple_pwm_pickup_off_its_estimate():
    """
    The observer takes the thermocouple's PWM pickup off its estimate.

    A low duty held for 3 minutes: the plant's thermocouple reads its pickup (App. D) on top of
    the wire; an observer that drives the model's pickup is not misled by it, one that does not
    (drive 0) takes it for heat.
    """
    def mean_error(with_pickup: bool) -> float:
        plant = BenchPlant(load_bench_params(None, load_n=2.5))
        firmware = bench_firmware(plant)
        model = ThermalModel.load(DEFAULT_THERMAL_MODEL)
        observer, drive, dt = ThermalObserver(model), PickupDrive(), 0.025
        errors, pickup_a = [], 0.0
        for k in range(int(180 / dt)):
            s = step_bench(firmware, 0.02 if k * dt > 10.0 else 0.0)
            length = float(model.length_m(plant.geometry.strain(s.encoder_counts)))
            observer.predict(s.battery_v * s.current_a, length, dt, pickup_a)
            observer.correct(s.thermocouple_c, dt)
            pickup_a = drive.update(s.duty, s.current_a, dt) if with_pickup else 0.0
            if k * dt > 120.0:
                errors.append(observer.estimate_c - plant.temperature_c)
        return float(np.mean(errors))

    blind, aware = mean_error(False), mean_error(True)
    # The pickup (about 1 K) shifts the reading; the observer, pulled by its model too, follows
    # the reading by a share of it. What is left is not the pickup's: the sensor's slow wander
    # (App. D, up to 0.8 K) and E.8's own error at this duty.
    assert blind - aware > 0.5
    assert abs(aware) < abs(blind)


def test_cap_holds_the_wire_near_the_limit_at_full_duty():
    """The controller asks for 100 % for 15 s: without the cap the wire passes 80 degC."""
    def run(capped: bool) -> float:
        plant = BenchPlant(load_bench_params(None, load_n=2.5))
        firmware = bench_firmware(plant)
        model = ThermalModel.load(DEFAULT_THERMAL_MODEL)
        observer = ThermalObserver(model)
        cap = HeatingCap(observer, limit_c=69.0)
        peak, duty, dt = 0.0, 0.0, 0.025
        for _ in range(int(15 / dt)):
            s = step_bench(firmware, duty)
            length = float(model.length_m(plant.geometry.strain(s.encoder_counts)))
            observer.predict(s.battery_v * s.current_a, length, dt)
            observer.correct(s.thermocouple_c, dt)
            cap.observe_power(s.battery_v * s.current_a, s.duty)
            duty = cap.apply(1.0, length) if capped else 1.0
            peak = max(peak, plant.temperature_c)
        assert not capped or cap.events >= 1
        return peak

    assert run(capped=False) > 80.0
    assert run(capped=True) < 75.0


def test_cap_is_open_until_it_knows_the_power_and_ignores_noisy_low_duty():
    observer = ThermalObserver(ThermalModel.load(DEFAULT_THERMAL_MODEL))
    observer.reset(30.0)
    cap = HeatingCap(observer, 69.0)
    assert cap.ceiling(0.06) == 1.0
    cap.observe_power(0.5, 0.05)  # below MIN_LEARNING_DUTY
    assert math.isnan(cap.full_power_w)
    cap.observe_power(8.0, 0.5)
    assert cap.full_power_w == pytest.approx(16.0)
    observer.reset(69.0)
    model = observer.model
    hold = float(model.conductance_w_k(0.06)) * (69.0 - model.ambient_c) / 16.0
    assert cap.ceiling(0.06) == pytest.approx(hold)  # at the limit: the duty that holds it there
