"""
The firmware core over the virtual plant, stepped in device time.

The firmware core over the virtual plant, stepped in device time: what it reports is what the
board's filters, scaling and limits make of the plant's raw signals.
"""

import math

import numpy as np
import pytest

from tentacle_driver.protocol import STATE_BITS, bench_sample, hall_volts
from tentacle_driver.virtual_firmware import (VirtualFirmware, bench_firmware, play_program,
                                              samples, step_bench)
from tentacle_model.bench import BenchPlant, load_bench_params
from tentacle_model.hall import HallCalibration
from tentacle_model.parameters import with_overrides
from tentacle_model.tentacle import CHANNELS, TentaclePlant, load_tentacle_params


def test_one_exchange_is_one_sample_period_and_the_sample_reads_the_plant_at_its_tick():
    plant = BenchPlant(load_bench_params())
    firmware = bench_firmware(plant)
    times = [step_bench(firmware, 0.05).time_s for _ in range(40)]
    assert np.allclose(np.diff(times), 0.025) and times[0] == pytest.approx(0.025)
    assert plant.time_s == pytest.approx(times[-1], abs=plant.params.simulation.substep_s)
    s = step_bench(firmware, 0.05)
    assert s.encoder_counts == plant.encoder_counts  # the encoder is read at the reporting tick


def test_the_current_is_the_firmware_s_2000_reading_mean_of_the_pwm_modulated_adc():
    plant = BenchPlant(load_bench_params())
    firmware = bench_firmware(plant)
    readings = np.array([s.current_a for s in play_program(firmware, [(0.0, 2.0), (0.1, 10.0)])])
    idle, on = readings[40:80], readings[-200:]
    # fig. 2.17b's 0.047 A per reading, averaged over 2000 (§2.4.4): about a milliamp
    assert np.std(idle) == pytest.approx(0.047 / math.sqrt(2000), rel=0.5)
    assert np.mean(on) == pytest.approx(0.1 * plant.current_on_a,
                                        rel=0.05)  # the mean of an on/off current


def test_the_thermocouple_is_the_25_read_mean_of_the_kmeter():
    plant = BenchPlant(load_bench_params())
    firmware = bench_firmware(plant)
    reported, raw = [], []
    for _ in range(400):
        reported.append(step_bench(firmware, 0.12).thermocouple_c)
        raw.append(plant.thermocouple_raw_c)
    assert np.std(np.diff(reported[200:])) < 0.5 * np.std(np.diff(raw[200:]))  # averaged
    assert reported[-1] < raw[-1]  # a 2.5 s mean lags a rising reading


def test_limits_clamp_and_a_duty_not_refreshed_times_out():
    plant = BenchPlant(load_bench_params())
    firmware = bench_firmware(plant, duty_max=0.3)
    assert step_bench(firmware, 0.2).duty == pytest.approx(0.2, abs=1e-4)
    assert step_bench(firmware, 0.9).duty == pytest.approx(0.3, abs=1e-4)  # clamped to LIMITS
    duties = [bench_sample_duty(firmware) for _ in range(20)]  # no host frame for 0.5 s
    assert duties[0] > 0.0 and duties[-1] == 0.0


def bench_sample_duty(firmware: VirtualFirmware) -> float:
    return bench_sample(samples(firmware.exchange(None))[-1]).duty


@pytest.mark.parametrize("cut_c", [60.0, 80.0])
def test_full_duty_is_cut_near_the_limit_and_never_reheats_until_cleared(cut_c):
    """
    Full duty is cut near the limit and never reheats until cleared.

    A host asking full duty for a minute: the firmware's cut (on the lag-compensated estimate)
    keeps the true wire within 3 K of its limit, latches while the host keeps asking, and lets the
    heat back only after CLEAR_FAULT once the reading has fallen 5 K below the cut.
    """
    plant = BenchPlant(load_bench_params())
    firmware = bench_firmware(plant, overheat_c=cut_c)
    states, peak, duties = [], 0.0, []
    for _ in range(int(60 / 0.025)):
        reported = samples(firmware.exchange([1.0]))[-1]
        states.append(reported["state"])
        duties.append(reported["duty"])
        peak = max(peak, plant.temperature_c)
    cut = next(k for k, state in enumerate(states) if state & STATE_BITS["overheat"])
    assert all(state & STATE_BITS["overheat"]
               for state in states[cut:])  # latched for the rest of the minute
    assert max(duties[cut + 1:]) == 0
    assert peak < cut_c + 3.0  # at full duty unchecked the wire passes 150 degC within a minute
    firmware.send("clear_fault")
    reported = samples(firmware.exchange([1.0]))[-1]
    assert reported["duty"] > 0 and firmware.event_counts["fault_cleared"] == 1


def test_the_tentacle_reports_its_joints_through_the_hall_filters():
    plant = TentaclePlant(load_tentacle_params())
    firmware = VirtualFirmware(plant)
    firmware.configure([0.5] * CHANNELS, 80.0, 0.3)
    calibration = HallCalibration.load(None)
    duties = [0.0] * CHANNELS
    duties[0] = 0.4  # axis x1's spring a
    errors = []
    for _ in range(300):
        fields = samples(firmware.exchange(duties))[-1]
        errors.append(calibration.angles_rad(hall_volts(fields)) - plant.angles_rad())
    assert abs(plant.angles_rad()[0]) > math.radians(2.0)  # the heated spring bends its joint
    # At rest, the filtered, 1/16-count Hall values through the calibration: a tenth of a degree.
    assert np.sqrt(np.mean(np.square(errors[-30:]))) < math.radians(0.2)


def test_a_plant_at_another_rate_than_the_firmware_is_refused():
    params = with_overrides(load_bench_params(), **{"sensors.sample_rate_hz": 50.0})
    with pytest.raises(ValueError, match="not the firmware's 40 Hz"):
        VirtualFirmware(BenchPlant(params))


def test_the_drivers_thermal_model_defaults_and_a_warm_step_it_catches():
    """
    The drivers' default thermal models, and a warm step the model catches.

    mock_driver sends the model identified on its own virtual bench, serial_driver none unless
    given one ('none' sends none on either); with it, a wire settled warm and stepped to full duty
    is cut below 85 degC, where the thermocouple alone lets it past.
    """
    from tentacle_driver.virtual_firmware import driver_thermal_model

    assert driver_thermal_model("", virtual_plant=False) is None
    assert driver_thermal_model("none", virtual_plant=True) is None
    model = driver_thermal_model("", virtual_plant=True)
    assert model is not None and model.heat_capacity_j_k > 0
    peaks = {}
    for name, thermal in (("thermocouple", None), ("model", model)):
        plant = BenchPlant(load_bench_params())
        firmware = bench_firmware(plant, overheat_c=80.0, thermal=thermal)
        for duty, seconds in ((0.12, 60.0), (1.0, 10.0)):
            for _ in range(int(seconds / 0.025)):
                firmware.exchange([duty])
                peaks[name] = max(peaks.get(name, 0.0), plant.temperature_c)
    assert peaks["model"] < 85.0 < peaks["thermocouple"], peaks
