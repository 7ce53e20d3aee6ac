"""Self-sensing's model: the fit, the file, the filter and the circuit's zero, synthetically."""

import json
import math

import numpy as np
import pytest

from tentacle_model.self_sensing import (REST_ESTIMATES, REST_S, CircuitZero, ResistanceFilter,
                                         SelfSensingError, SelfSensingEstimator,
                                         SelfSensingModel, cold_rest_mask, fit_load)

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
    model = SelfSensingModel(tuple(fits), True, ("a", "b"))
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
])
def test_a_damaged_model_file_is_refused_saying_where(tmp_path, change, message):
    t, duty, temperature, resistance, strain = synthetic(2.5)
    model = SelfSensingModel((fit_load(2.5, resistance, temperature, strain,
                                       cold_rest_mask(t, duty, temperature)),), True)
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


def test_the_filter_weighs_each_estimate_by_its_variance():
    f = ResistanceFilter(time_constant_s=1.0)
    f.add(0.0, 1.0, 1e-6)
    # A noisy period (few pairs) barely moves it; a precise one moves it most of the way.
    assert f.add(0.025, 2.0, 1e-4) == pytest.approx(1.0 + 1.0 / 101.0 * 1.0, rel=1e-2)
    assert f.add(0.05, 2.0, 1e-7) > 1.8
    # Old estimates are forgotten with the time constant.
    late = ResistanceFilter(time_constant_s=0.1)
    late.add(0.0, 1.0, 1e-6)
    assert late.add(2.0, 2.0, 1e-6) == pytest.approx(2.0, abs=1e-6)
    with pytest.raises(SelfSensingError):
        ResistanceFilter(0.0)


def test_the_circuit_zero_is_learnt_on_a_cold_rest_only():
    fits = []
    for load in (2.0, 3.0):
        t, duty, temperature, resistance, strain = synthetic(load)
        fits.append(fit_load(load, resistance, temperature, strain,
                             cold_rest_mask(t, duty, temperature)))
    model = SelfSensingModel(tuple(fits), True)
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
                                       cold_rest_mask(t, duty, temperature)),), True)
    estimator = SelfSensingEstimator(model, 2.5, 0.25, circuit_zero=False)
    assert estimator.strain() is None
    estimator.observe_resistance(0.0, 1.2, 1e-6, 0.1)
    assert estimator.strain() is None  # no temperature yet
    estimator.observe_temperature(40.0)
    assert estimator.strain() == pytest.approx(float(model.strain(1.2, 40.0, 2.5)))
    assert math.isfinite(estimator.filter.value)
