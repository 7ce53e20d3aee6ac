"""Self-sensing's model: the fit, the file, the filter and the circuit's zero, synthetically."""

import json
import math

import numpy as np
import pytest

from tentacle_model.self_sensing import (REST_ESTIMATES, REST_S, CircuitZero, PhaseRate,
                                         ResistanceFilter, SelfSensingError,
                                         SelfSensingEstimator, SelfSensingModel, cold_rest_mask,
                                         fit_load, phase_rate_of)
from tentacle_model.thermal import DEFAULT_THERMAL_MODEL, ThermalModel

RATE_HZ = 40.0


def synthetic(load_n: float, seconds: float = 600.0, seed: int = 0):
    """Return a spring's record whose strain is exactly c0 + c1 R + c2 T, a cold rest first."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, seconds, 1.0 / RATE_HZ)
    duty = np.where(t < 60.0, 0.0, 0.1 + 0.05 * np.sin(t / 20.0))
    temperature = np.where(t < 60.0, 22.0, 40.0 + 15.0 * np.sin(t / 20.0))
    resistance = np.where(t < 60.0, 1.17 + 2e-4 * (temperature - 22.0),
                          1.20 + 0.06 * np.sin(t / 20.0 + 0.3) + rng.normal(0, 1e-4, t.size))
    strain = -4.0 + 4.5 * resistance - 0.0004 * temperature + 0.05 * (load_n - 2.5)
    return t, duty, temperature, resistance, strain


def test_a_fit_finds_the_coefficients_and_the_cold_rest():
    t, duty, temperature, resistance, strain = synthetic(2.5)
    rest = cold_rest_mask(t, duty, temperature)
    assert rest.any() and np.all(t[rest] >= REST_S) and np.all(t[rest] < 60.0)
    fit = fit_load(2.5, resistance, temperature, strain, rest)
    assert fit.coefficients == pytest.approx((-4.0 - 0.0, 4.5, -0.0004), abs=1e-6)
    assert fit.rmse < 1e-9
    assert fit.cold_ohm == pytest.approx(1.17, abs=1e-6)
    # Without the thermocouple the fit puts the temperature's share on R and 1.
    blind = fit_load(2.5, resistance, temperature, strain, rest, temperature_input=False)
    assert blind.coefficients[2] == 0.0 and blind.rmse > fit.rmse


def test_loads_interpolate_and_the_file_round_trips(tmp_path):
    fits = []
    for load in (2.0, 3.0):
        t, duty, temperature, resistance, strain = synthetic(load)
        fits.append(fit_load(load, resistance, temperature, strain,
                             cold_rest_mask(t, duty, temperature)))
    rate = PhaseRate(span_ohm=0.15, latent_energy_j=11.5, conductance_w_k=0.045, ambient_c=22.0)
    model = SelfSensingModel(tuple(fits), True, 1e-5, rate, ("a", "b"))
    assert model.strain(1.2, 40.0, 2.5) == pytest.approx(-4.0 + 4.5 * 1.2 - 0.016, abs=1e-6)
    assert model.strain(1.2, 40.0, 2.5, offset_ohm=0.01) == pytest.approx(
        model.strain(1.19, 40.0, 2.5))
    path = tmp_path / "ss.json"
    model.save(path)
    assert SelfSensingModel.load(path) == model


@pytest.mark.parametrize("change, message", [
    (lambda d: d.update(format="x"), "not a tentacle-self-sensing file"),
    (lambda d: d.update(version=9), "version 9 is not supported"),
    (lambda d: d["fits"][0].update(coefficients=[1.0, 2.0]),
     r"'fits\[0\].coefficients' must be 3"),
    (lambda d: d["fits"][0].update(rmse="high"), r"'fits\[0\].rmse' must be a finite number"),
    (lambda d: d["fits"][0]["coefficients"].__setitem__(1, 0.0), "c1 != 0"),
    (lambda d: d.update(fits=[d["fits"][0], d["fits"][0]]), "must rise strictly"),
    (lambda d: d.update(temperature_input="yes"), "'temperature_input' must be true or false"),
    (lambda d: d.update(process_noise_ohm2_per_s=0.0), "must be > 0"),
    (lambda d: d.update(phase_rate={"span_ohm": 0.1}), r"'phase_rate.latent_energy_j' must be"),
    (lambda d: d.update(phase_rate={"span_ohm": -0.1, "latent_energy_j": 1.0,
                                    "conductance_w_k": 0.0, "ambient_c": 20.0}), "span_ohm > 0"),
])
def test_a_damaged_model_file_is_refused_saying_where(tmp_path, change, message):
    t, duty, temperature, resistance, strain = synthetic(2.5)
    model = SelfSensingModel((fit_load(2.5, resistance, temperature, strain,
                                       cold_rest_mask(t, duty, temperature)),), True, 1e-5)
    path = tmp_path / "ss.json"
    model.save(path)
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))
    with pytest.raises(SelfSensingError, match=message) as error:
        SelfSensingModel.load(path)
    assert str(path) in str(error.value)


def test_too_little_data_or_no_transformation_is_refused():
    t, duty, temperature, resistance, strain = synthetic(2.5)
    rest = cold_rest_mask(t, duty, temperature)
    with pytest.raises(SelfSensingError, match="self_sensing on"):
        fit_load(2.5, resistance[:10], temperature[:10], strain[:10], rest[:10], where="bag")
    with pytest.raises(SelfSensingError, match="never transformed"):
        fit_load(2.5, np.full(t.size, 1.2), temperature, strain, rest, where="bag")
    with pytest.raises(SelfSensingError, match="cold-rest estimates"):
        fit_load(2.5, resistance, temperature, strain, np.zeros(t.size, bool), where="bag")


def test_the_filter_follows_a_precise_estimate_at_once_and_a_noisy_one_slowly():
    f = ResistanceFilter(process_noise_ohm2_per_s=1e-5)
    f.add(0.0, 1.0, 1e-6)
    # 25 ms later the state is uncertain by 1e-6 + 2.5e-7: a noisy period (few pairs) barely
    # moves it, a precise one (a high duty's many pairs) most of the way.
    assert f.add(0.025, 2.0, 1e-3) == pytest.approx(1.0 + 1.25e-6 / (1.25e-6 + 1e-3), rel=1e-6)
    assert f.add(0.05, 2.0, 1e-8) > 1.99
    # After a long gap (a sensing pulse's 0.5 s at duty 0) the next estimate counts more.
    slow, gap = ResistanceFilter(1e-5), ResistanceFilter(1e-5)
    for filt, dt in ((slow, 0.025), (gap, 0.5)):
        filt.add(0.0, 1.0, 1e-6)
        filt.add(dt, 2.0, 1e-5)
    assert gap.value > slow.value
    with pytest.raises(SelfSensingError):
        ResistanceFilter(0.0)


def test_the_phase_rate_opens_the_filter_while_heat_drives_a_transformation():
    rate = phase_rate_of(ThermalModel.load(DEFAULT_THERMAL_MODEL), span_ohm=0.15)
    # All of 6 W into latent heat moves R by its span over E / 6 W; at rest in the room, nothing.
    assert rate.ohm_per_s(6.0, rate.ambient_c) == pytest.approx(0.15 * 6.0 / rate.latent_energy_j)
    assert rate.ohm_per_s(0.0, rate.ambient_c) == 0.0
    assert rate.ohm_per_s(0.0, rate.ambient_c + 40.0) > 0.0  # cooling by convection
    assert rate.ohm_per_s(math.nan, math.nan) == 0.0
    driven, idle = ResistanceFilter(1e-6), ResistanceFilter(1e-6)
    for f, q in ((driven, rate.ohm_per_s(6.0, 40.0)), (idle, 0.0)):
        f.add(0.0, 1.20, 1e-6)
        f.add(0.025, 1.25, 1e-5, q)
    assert driven.value > idle.value + 0.01


def test_the_circuit_zero_is_learnt_on_a_cold_rest_only():
    fits = []
    for load in (2.0, 3.0):
        t, duty, temperature, resistance, strain = synthetic(load)
        fits.append(fit_load(load, resistance, temperature, strain,
                             cold_rest_mask(t, duty, temperature)))
    model = SelfSensingModel(tuple(fits), True, 1e-5)
    zero = CircuitZero(model, 2.5)
    stamps = np.arange(0.0, 60.0, 0.5)  # sensing pulses at 2 Hz
    for s in stamps:  # heating: nothing learnt
        zero.observe(s, 0.1, 1.25, 40.0)
    assert not zero.learnt
    for s in stamps + 60.0:  # a cold rest with the contacts 30 mOhm up
        zero.observe(s, 0.0, 1.17 + 0.03, 22.0)
    assert zero.learnt and zero.offset_ohm == pytest.approx(0.03, abs=1e-6)
    # Too warm to be saturated martensite: ignored.
    warm = CircuitZero(model, 2.5)
    for s in stamps:
        warm.observe(s, 0.0, 1.25, 35.0)
    assert not warm.learnt
    assert len([s for s in stamps if s >= REST_S]) >= REST_ESTIMATES


def test_the_estimator_waits_for_its_inputs_then_gives_the_model_strain():
    t, duty, temperature, resistance, strain = synthetic(2.5)
    model = SelfSensingModel((fit_load(2.5, resistance, temperature, strain,
                                       cold_rest_mask(t, duty, temperature)),), True, 1e-5)
    estimator = SelfSensingEstimator(model, 2.5, circuit_zero=False)
    assert estimator.strain() is None
    estimator.observe_resistance(0.0, 1.2, 1e-6, 0.1)
    assert estimator.strain() is None  # no temperature yet
    estimator.observe_temperature(40.0)
    assert estimator.strain() == pytest.approx(float(model.strain(1.2, 40.0, 2.5)))
    assert math.isfinite(estimator.filter.value)
