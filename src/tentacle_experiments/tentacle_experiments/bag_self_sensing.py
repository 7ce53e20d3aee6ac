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
from tentacle_model.self_sensing import (ESTIMATOR_TIME_CONSTANT_S, ResistanceFilter,
                                         SelfSensingError, SelfSensingModel, cold_rest_mask,
                                         fit_load)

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

    def filtered_ohm(self, time_constant_s: float = ESTIMATOR_TIME_CONSTANT_S) -> np.ndarray:
        """Return the resistance as the estimator node sees it (``ResistanceFilter``)."""
        f = ResistanceFilter(time_constant_s)
        return np.array([f.add(t, r, v) for t, r, v in zip(self.time_s, self.resistance_ohm,
                                                           self.variance_ohm2)])


def read_resistance(bag: Path, load_n: float | None = None) -> ResistanceSeries:
    """Read one bag's /bench/resistance on its samples; refused with the bag named."""
    data, extra = load_data(bag, load_n, [topics.BENCH_RESISTANCE])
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
    return ResistanceSeries(str(bag), data.load_n, t[on_sample],
                            series.values("resistance")[on_sample],
                            series.values("variance")[on_sample], data.strain[pick],
                            data.temperature_c[pick], data.duty[pick])


def read_all(paths: list[str]) -> list[ResistanceSeries]:
    """Every bag under ``paths`` (a ``BAG:LOAD`` names its load), read."""
    try:
        return [read_resistance(bag, load) for bag, load in find_bags_with_loads(paths)]
    except BagError as error:
        raise SelfSensingError(str(error)) from None


def identify_self_sensing(paths: list[str], *, temperature_input: bool = True,
                          filtered: bool = True) -> SelfSensingModel:
    """
    Fit one strain-from-resistance per load over the bags under ``paths``.

    ``filtered``: fit on the resistance as the estimator filters it (what it will see), else on
    the firmware's raw estimates.
    """
    runs = read_all(paths)
    by_load: dict[float, list[ResistanceSeries]] = {}
    for run in runs:
        by_load.setdefault(run.load_n, []).append(run)
    fits = []
    for load, group in sorted(by_load.items()):
        def joined(values) -> np.ndarray:
            return np.concatenate([values(run) for run in group])
        resistance = joined(lambda run: run.filtered_ohm() if filtered else run.resistance_ohm)
        rest = joined(lambda run: cold_rest_mask(run.time_s, run.duty, run.temperature_c))
        fits.append(fit_load(load, resistance, joined(lambda run: run.temperature_c),
                             joined(lambda run: run.strain), rest,
                             temperature_input=temperature_input,
                             where=", ".join(run.bag for run in group)))
    return SelfSensingModel(tuple(fits), temperature_input, tuple(run.bag for run in runs))


def score(model: SelfSensingModel, run: ResistanceSeries, stroke: float,
          offset_ohm: float = 0.0) -> dict[str, float]:
    """RMSE and max error of ``model`` on ``run`` against its encoder, in % of ``stroke``."""
    estimate = model.strain(run.filtered_ohm(), run.temperature_c, run.load_n, offset_ohm)
    error = estimate - run.strain
    return {"rmse_pct": float(100.0 * np.sqrt(np.mean(error ** 2)) / stroke),
            "max_pct": float(100.0 * np.max(np.abs(error)) / stroke)}
