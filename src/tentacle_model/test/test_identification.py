"""Identification numerics on synthetic data whose true model is known."""

import numpy as np
import pytest

from tentacle_model.model_files import load_model
from tentacle_model.forc_surface import forc_from_density
from tentacle_model.hysteresis import PreisachModel
from tentacle_model.identification import (IdentificationError, LoadData, grid_nodes,
                                           identify_forc,
                                           identify_least_squares, relay_states)
from tentacle_model.thermal_identification import fit_thermal_model

NODES = grid_nodes()
TRUE = forc_from_density(NODES, lambda a,
                         b: 0.004 * np.exp(-((a - 44.0) ** 2 + (b - 36.0) ** 2) / 60.0))
STROKE = TRUE[-1, 0]


def truth():
    return PreisachModel.from_forc(NODES, NODES, TRUE, offset=0.9)


def ramp(a, b, rate=0.5, dt=0.5):
    n = max(2, int(abs(b - a) / (rate * dt)))
    return np.linspace(a, b, n)


def forc_history(alphas, cold=22.0):
    """
    Return a cooling FORC's temperature and duty marker.

    Temperature and a duty marker for cooling FORCs: heat (duty 1) to alpha', hold, cool (duty
    0).
    """
    temps, duty = [np.full(80, cold)], [np.zeros(80)]
    for a in alphas:
        up = np.concatenate([ramp(cold, a), np.full(80, a)])
        down = np.concatenate([ramp(a, cold), np.full(80, cold)])
        temps += [up, down]
        duty += [np.full(up.size, a / 100.0), np.zeros(down.size)]
    t = np.concatenate(temps)
    return t, np.concatenate(duty)


def strain_of(history):
    m = truth()
    m.reset(history[0])
    return np.array([m.update(x) for x in history])


def test_forc_identification_recovers_a_classical_model():
    temps, duty = forc_history(np.linspace(27.0, 66.0, 14))
    t = np.arange(temps.size) * 0.5
    data = LoadData(2.5, t, temps, strain_of(temps), duty, "synthetic")
    model = identify_forc([data], NODES, dual=False)
    # Reversals fall between the nodes: linear interpolation across 3 K of reversal
    # temperature is the method's own error (the 5th-degree fits add little here).
    error = np.nanmax(np.abs(model.surfaces[0].forc - TRUE))
    assert error < 0.05 * STROKE
    assert model.offsets[0] == pytest.approx(0.9, abs=0.01 * STROKE)


def test_an_identified_model_never_predicts_above_the_saturated_strain_it_measured(tmp_path):
    temps, duty = forc_history(np.linspace(27.0, 66.0, 14))
    t = np.arange(temps.size) * 0.5
    model = identify_forc([LoadData(2.5, t, temps, strain_of(temps), duty, "synthetic")], NODES,
                          dual=False)
    top = 0.9 + STROKE
    assert model.measured_tops[0] == pytest.approx(top, abs=1e-3 * STROKE)
    # A surface whose own top lies above the measurement, as an overshooting fit's does.
    lifted = TRUE.copy()
    lifted[-1, :] += 0.05 * STROKE * np.linspace(1.0, 0.0, len(NODES))
    history = np.concatenate([ramp(22.0, 70.0), ramp(70.0, 50.0), ramp(50.0, 22.0)])
    raw = PreisachModel.from_forc(NODES, NODES, lifted, offset=0.9)
    clamped = PreisachModel.from_forc(NODES, NODES, lifted, offset=0.9, measured_tops=[top])
    for m in (raw, clamped):
        m.reset(22.0)
    raw_strain = np.array([raw.update(x) for x in history])
    clamped_strain = np.array([clamped.update(x) for x in history])
    assert raw_strain.max() > top + 0.01 * STROKE  # the failure the clamp is for
    assert clamped_strain.max() <= top + 1e-12
    np.testing.assert_allclose(clamped_strain, np.minimum(raw_strain, top))
    clamped.save(tmp_path / "m.json")
    assert load_model(tmp_path / "m.json").measured_tops == [top]
    assert truth().measured_tops is None  # synthetic: the pure Preisach sum


def test_holes_and_non_monotone_curves_are_refused():
    temps, duty = forc_history([30.0, 33.0, 36.0])  # nothing above 36 degC
    t = np.arange(temps.size) * 0.5
    with pytest.raises(IdentificationError,
                       match=r"hole in the grid at alpha=43, beta=25 degC: the nearest "
                       r"recorded cooling reversal is 7\.0 K from 43 "
                       r"degC"):
        identify_forc([LoadData(2.5, t, temps, strain_of(temps), duty, "bag A")], NODES,
                      dual=False)
    with pytest.raises(IdentificationError,
                       match=r"bag A: hole in the grid: \d+ of 91 cells \(alpha 37\.\.64"):
        identify_least_squares([LoadData(2.5, t, temps, strain_of(temps), duty, "bag A")], NODES)
    temps, duty = forc_history(np.linspace(27.0, 66.0, 14))
    strain = strain_of(temps)
    cooling = np.flatnonzero(duty == 0)
    bump = cooling[(cooling > temps.size // 2)][200:260]
    strain[bump] += 0.1  # strain rising while the spring cools
    with pytest.raises(IdentificationError, match=r"bag B: cooling curve at t=.* not monotone"):
        identify_forc([LoadData(2.5, np.arange(temps.size) * 0.5, temps, strain, duty, "bag B")],
                      NODES, dual=False)


def test_relay_states_follow_the_relay_rule():
    states = relay_states(np.array([20.0, 40.0, 35.0, 29.0, 45.0]), np.array([38.0, 44.0]),
                          np.array([30.0, 30.0]))
    assert states.tolist() == [[0, 0], [1, 0], [1, 0], [0, 0], [1, 1]]


def test_least_squares_recovers_a_grid_model_on_held_out_histories():
    rng = np.random.default_rng(4)

    def history(n):
        return np.concatenate([[22.0], np.repeat(rng.uniform(22.0, 66.0, n), 4)])
    train = history(600)
    data = LoadData(2.5, np.arange(train.size) * 0.5, train, strain_of(train),
                    np.zeros(train.size), "synthetic")
    model = identify_least_squares([data], NODES, sample_rate_hz=2.0, regularization=1e-4)
    test = history(150)
    model.reset(test[0])
    predicted = np.array([model.update(x) for x in test])
    assert np.sqrt(np.mean((predicted - strain_of(test)) ** 2)) < 0.02 * STROKE


def test_thermal_model_fit_recovers_e8():
    rng = np.random.default_rng(0)
    u = rng.uniform(3.6, 4.0, 30)
    i = rng.uniform(0.0, 0.6, 30)
    length = rng.uniform(0.04, 0.07, 30)
    temp = 22.0 + u * i / (0.2 * length + 0.025)
    model = fit_thermal_model(u, i, length, temp + rng.normal(0, 0.05, 30), 22.0)
    assert model.a_w_per_k_m == pytest.approx(0.2, rel=0.1)
    assert model.b_w_per_k == pytest.approx(0.025, rel=0.05)
    with pytest.raises(IdentificationError, match="too few"):
        fit_thermal_model(u[:2], i[:2], length[:2], temp[:2], 22.0)


def test_least_squares_fits_a_strain_that_falls_while_heating_with_the_reversible_term():
    # strain per K, about 0.6 % of the stroke per 10 K: expansion beyond the transformation
    slope = -4e-4
    rng = np.random.default_rng(5)
    # Heated well past austenite saturation (64 degC), as isobaric tests are: there the strain
    # falls.
    train = np.concatenate([[22.0], np.repeat(rng.uniform(22.0, 100.0, 400), 4)])
    strain = strain_of(train) + slope * (train - NODES[0])
    data = LoadData(2.5, np.arange(train.size) * 0.5, train, strain, np.zeros(train.size),
                    "synthetic")
    errors = {}
    for reversible in (False, True):
        fitted = identify_least_squares([data], NODES, regularization=1e-4, reversible=reversible)
        fitted.reset(train[0])
        errors[reversible] = np.sqrt(np.mean((fitted.predict(train) - strain) ** 2))
    assert fitted.reversible_per_k[0] == pytest.approx(slope, rel=0.1)
    assert errors[True] < 0.005 * STROKE and errors[True] < 0.5 * errors[False]
