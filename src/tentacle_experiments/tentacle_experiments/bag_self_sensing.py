"""
Self-sensing from bags: ``tentacle_model.self_sensing``'s fit and its held-out score.

A bag recorded with the driver's ``self_sensing`` on (any identification program through the
graph, ``./tentacle experiment ... --self-sensing`` in process) has /bench/resistance beside the
encoder's strain and the thermocouple; the same bags that identify the temperature model. The
resistance estimates sit on the samples' own stamps (the firmware sends both from one tick), so
each takes the strain, temperature and applied duty of its sample. Bags at one load are pooled;
each load is one fit.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tentacle_bag import BagError
from tentacle_model import topics
from tentacle_model.self_sensing import (PROCESS_NOISE_GRID_OHM2_PER_S, PhaseRate,
                                         SelfSensingError, SelfSensingEstimator,
                                         SelfSensingModel, cold_rest_mask, filtered, fit_load,
                                         phase_rate_of)
from tentacle_model.thermal import DEFAULT_THERMAL_MODEL, ThermalModel, ThermalModelError

from .bag_identification import find_bags_with_loads, load_data


@dataclass(frozen=True)
class ResistanceSeries:
    """One bag's resistance estimates with their sample's strain, temperature and duty."""

    bag: str
    load_n: float
    time_s: np.ndarray
    resistance_ohm: np.ndarray
    variance_ohm2: np.ndarray
    strain: np.ndarray
    temperature_c: np.ndarray
    duty: np.ndarray
    power_w: np.ndarray  # the bench's battery voltage times its current (NaN: not recorded)

    def rates(self, model_rate: PhaseRate | None) -> np.ndarray:
        """Return how fast R may move at each estimate (``PhaseRate``; 0 without one)."""
        if model_rate is None:
            return np.zeros(self.time_s.shape)
        pairs = zip(self.power_w, self.temperature_c)
        return np.array([model_rate.ohm_per_s(p, t) for p, t in pairs])


def read_resistance(bag: Path, load_n: float | None = None) -> ResistanceSeries:
    """Read one bag's /bench/resistance on its samples; refused with the bag named."""
    data, extra = load_data(bag, load_n, [topics.BENCH_RESISTANCE, topics.BENCH_POWER])
    series = extra["series"].get(topics.BENCH_RESISTANCE)
    if series is None or not series.messages:
        raise SelfSensingError(f"{bag}: no /bench/resistance (record with the driver's "
                               "self_sensing on: ./tentacle experiment ... --self-sensing)")
    t = series.time_since_s(data.origin_ns)
    index = np.clip(np.searchsorted(data.t, t), 0, data.t.size - 1)
    before = np.clip(index - 1, 0, None)
    nearest = np.where(np.abs(data.t[before] - t) < np.abs(data.t[index] - t), before, index)
    on_sample = np.abs(data.t[nearest] - t) < 1e-3
    if not on_sample.any():
        raise SelfSensingError(f"{bag}: no /bench/resistance stamp falls on a sample's")
    pick = nearest[on_sample]
    power = extra["series"].get(topics.BENCH_POWER)
    if power is not None and power.messages:
        watts = power.values("voltage") * np.abs(power.values("current"))
        power_w = np.interp(t[on_sample], power.time_since_s(data.origin_ns), watts)
    else:
        power_w = np.full(pick.shape, np.nan)
    return ResistanceSeries(str(bag), data.load_n, t[on_sample],
                            series.values("resistance")[on_sample],
                            series.values("variance")[on_sample], data.strain[pick],
                            data.temperature_c[pick], data.duty[pick], power_w)


def read_all(paths: list[str]) -> list[ResistanceSeries]:
    """Every bag under ``paths`` (a ``BAG:LOAD`` names its load), read."""
    try:
        return [read_resistance(bag, load) for bag, load in find_bags_with_loads(paths)]
    except BagError as error:
        raise SelfSensingError(str(error)) from None


def identify_self_sensing(paths: list[str], *, temperature_input: bool = True,
                          thermal_model: str | Path | None = None) -> SelfSensingModel:
    """
    Fit one strain-from-resistance per load over the bags under ``paths``.

    The fit is on the resistance as the estimator will filter it: opened by the phase's rate
    (``PhaseRate`` from ``thermal_model``, the spring's identify-thermal file, default the shipped
    one) and otherwise a random walk whose process noise is the one of
    ``PROCESS_NOISE_GRID_OHM2_PER_S`` under which these bags fit best (summed squared residual over
    every load): the same bags choose it, none held out.
    """
    runs = read_all(paths)
    try:
        thermal = ThermalModel.load(thermal_model or DEFAULT_THERMAL_MODEL)
    except ThermalModelError as error:
        raise SelfSensingError(str(error)) from None
    everything = np.concatenate([run.resistance_ohm for run in runs])
    rate = phase_rate_of(thermal, float(np.percentile(everything, 99.5)
                                        - np.percentile(everything, 0.5)))
    rates = {id(run): run.rates(rate) for run in runs}  # what no process noise changes, once
    by_load: dict[float, list[ResistanceSeries]] = {}
    for run in runs:
        by_load.setdefault(run.load_n, []).append(run)
    fixed = {load: (np.concatenate([r.temperature_c for r in group]),
                    np.concatenate([r.strain for r in group]),
                    np.concatenate([cold_rest_mask(r.time_s, r.duty, r.temperature_c)
                                    for r in group]))
             for load, group in by_load.items()}

    def fits_under(noise: float) -> list:
        fits = []
        for load, group in sorted(by_load.items()):
            resistance = np.concatenate([
                filtered(r.time_s, r.resistance_ohm, r.variance_ohm2, noise, rates[id(r)])
                for r in group])
            temperature, strain, rest = fixed[load]
            fits.append(fit_load(load, resistance, temperature, strain, rest,
                                 temperature_input=temperature_input,
                                 where=", ".join(run.bag for run in group)))
        return fits
    trials = {noise: fits_under(noise) for noise in PROCESS_NOISE_GRID_OHM2_PER_S}
    best = min(trials, key=lambda noise: sum(f.rmse ** 2 * f.samples for f in trials[noise]))
    return SelfSensingModel(tuple(trials[best]), temperature_input, best, rate,
                            tuple(run.bag for run in runs))


def estimate(model: SelfSensingModel, run: ResistanceSeries, *,
             circuit_zero: bool = True) -> np.ndarray:
    """
    Return the strain self_sensing_estimator publishes along ``run``, estimate by estimate.

    The node's own ``SelfSensingEstimator`` replayed: each estimate's sample temperature, then
    its resistance, then the strain; ``circuit_zero``: the circuit's drift learnt on cold rests.
    """
    estimator = SelfSensingEstimator(model, run.load_n, circuit_zero)
    out = np.empty(run.time_s.shape)
    for k in range(run.time_s.size):
        estimator.observe_temperature(float(run.temperature_c[k]))
        estimator.observe_power(float(run.power_w[k]))
        estimator.observe_resistance(float(run.time_s[k]), float(run.resistance_ohm[k]),
                                     float(run.variance_ohm2[k]), float(run.duty[k]))
        value = estimator.strain()
        out[k] = np.nan if value is None else value
    return out


def score(model: SelfSensingModel, run: ResistanceSeries, stroke: float, *,
          circuit_zero: bool = True, after_s: float = 0.0) -> dict[str, float]:
    """
    Return ``model``'s RMSE and max error on ``run`` against its encoder, in % of ``stroke``.

    As the estimator node would have published it (``estimate``), from ``after_s`` into the run.
    """
    error = estimate(model, run, circuit_zero=circuit_zero) - run.strain
    error = error[(run.time_s - run.time_s[0] >= after_s) & np.isfinite(error)]
    return {"rmse_pct": float(100.0 * np.sqrt(np.mean(error ** 2)) / stroke),
            "max_pct": float(100.0 * np.max(np.abs(error)) / stroke)}
