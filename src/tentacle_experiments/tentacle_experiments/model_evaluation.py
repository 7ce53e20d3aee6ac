"""
Held-out evaluation of a hysteresis model on the virtual bench (figs. 3.5, 3.7, 3.8, 3.15).

Each trajectory is a duty program the identification experiments never played; the
model is fed what it was identified on (its ``input_kind``: the thermocouple's reading, or
the wire's temperature smoothed from it and the power, as ``identify --input estimated``
made it) and compared with the encoder's strain. Errors are in % of the plant's major-loop
stroke at that load. ``wire`` feeds the plant's true wire temperature, which no sensor gives:
benchmarks use it to show what is left of the rate dependence once the input is exact.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from tentacle_driver.virtual_firmware import bench_firmware, play_program
from tentacle_model.bench import SATURATION_DUTY, BenchParams, BenchPlant
from tentacle_model.hysteresis import MODEL_INPUTS, ModelError, PreisachModel
from tentacle_model.thermal import (DEFAULT_THERMAL_MODEL, ThermalModel,
                                    ThermalRecord, pickup_drive_a,
                                    smooth_temperature)

# Issue 3's accuracy bars at 2.5 N: RMSE in % of the major-loop stroke, per trajectory.
ACCURACY_BARS_PCT = {"major": 2.0, "minor": 5.0}
EVALUATION_INPUTS = MODEL_INPUTS + ("wire",)


def _duty_for(plant_params: BenchParams, temperature_c: float) -> float:
    """
    Return the steady duty that holds ``temperature_c``.

    Steady duty that holds ``temperature_c``: Brent's method on a fresh plant's temperature
    after 200 s at a duty (monotone in it), to 1e-5 of duty; the ends of 0..0.3 when it lies beyond
    them.
    """

    def excess_k(duty: float) -> float:
        plant = BenchPlant(plant_params)
        plant.set_duty(duty)
        plant.advance(200.0)
        return plant.temperature_c - temperature_c

    lo, hi = 0.0, 0.3
    if excess_k(lo) >= 0.0:
        return lo
    if excess_k(hi) <= 0.0:
        return hi
    return float(brentq(excess_k, lo, hi, xtol=1e-5))


def trajectories(params: BenchParams, seed: int = 11) -> dict[str, list[tuple[float, float]]]:
    """Duty programs: name -> [(duty, seconds), ...]; all start from cold martensite."""
    ramp = [(SATURATION_DUTY * k / 30, 10.0) for k in range(31)]
    major = [(0.0, 30.0)] + ramp + [(SATURATION_DUTY, 30.0)] + ramp[::-1] + [(0.0, 150.0)]
    d = {t: _duty_for(params, t) for t in (26.0, 28.0, 32.0, 40.0, 42.0, 56.0)}
    minor = [(0.0, 30.0),
             (d[40.0], 120.0),
             (d[32.0], 150.0),                     # fig. 3.7: heat to 40, cool to 32
             (SATURATION_DUTY, 90.0), (d[26.0], 200.0), (d[42.0], 150.0),
             (0.0, 200.0),  # fig. 3.8a
             (d[40.0], 120.0), (d[28.0], 150.0), (d[56.0], 150.0),
             (0.0, 200.0)]         # fig. 3.8b
    rng = np.random.default_rng(seed)
    random = [(0.0, 30.0)] + [(float(rng.uniform(0.0, 0.15)),
                               float(rng.uniform(10.0, 40.0))) for _ in range(40)]
    probe = BenchPlant(params)
    probe.advance(0.1)
    on_current = probe.current_on_a
    fast = [(0.0, 30.0), (min(1.0, 3.0 / on_current), 6.0), (0.0, 150.0)]
    slow = [(0.0, 30.0), (min(1.0, 0.5 / on_current), 200.0), (0.0, 150.0)]
    return {"major": major, "minor": minor, "random": random, "fast_heating": fast,
            "slow_heating": slow}


@dataclass
class Trace:
    t: np.ndarray
    temperature_c: np.ndarray
    measured: np.ndarray
    predicted: np.ndarray


def run_trajectory(model: PreisachModel, params: BenchParams, program, *,
                   input_kind: str | None = None,
                   thermal: ThermalModel | None = None) -> Trace:
    """
    Play ``program`` through the firmware on a fresh plant, ``model`` fed ``input_kind``.

    ``program`` played through the firmware on a fresh plant, ``model`` fed ``input_kind``
    (default: the model's own;
    ``estimated`` smooths with ``thermal``, default the shipped bench model).
    """
    kind = model.input_kind if input_kind is None else input_kind
    if kind not in EVALUATION_INPUTS:
        raise ModelError(f"unknown input '{kind}' (known: {', '.join(EVALUATION_INPUTS)})")
    plant = BenchPlant(params)
    a = np.array([(s.time_s, s.thermocouple_c, plant.geometry.strain(s.encoder_counts),
                   s.battery_v, s.current_a,
                   s.duty,
                   plant.temperature_c) for s in play_program(bench_firmware(plant), program)])
    t, thermocouple, strain, volts, amps, duty, wire = a.T
    if kind == "thermocouple":
        fed = thermocouple
    elif kind == "wire":
        fed = wire
    else:
        thermal = thermal if thermal is not None else ThermalModel.load(_thermal_model_of(model))
        fed = smooth_temperature(thermal,
                                 ThermalRecord(t, volts * amps, thermal.length_m(strain),
                                               thermocouple,
                                               pickup_drive_a(duty, amps, t)))
    probe = model.copy()
    probe.reset(float(fed[0]))
    load = params.load.force_n
    return Trace(t, fed, strain, probe.predict(fed, np.full(fed.size, load)))


def evaluate(model: PreisachModel, params: BenchParams, *, input_kind: str | None = None,
             thermal: ThermalModel | None = None,
             programs: dict[str,
                            list[tuple[float,
                                       float]]] | None = None) -> tuple[dict, dict[str, Trace]]:
    """
    Score ``model``'s RMSE and max error per trajectory in % of the stroke.

    RMSE and max error per trajectory in % of the plant's major-loop stroke; ``programs``:
    ``trajectories(params)`` when the caller has them already (they take a few seconds).
    """
    if thermal is None and (model.input_kind if input_kind is None else input_kind) == "estimated":
        thermal = ThermalModel.load(_thermal_model_of(model))  # once for every trajectory
    programs = trajectories(params) if programs is None else programs
    traces = {name: run_trajectory(model, params, program, input_kind=input_kind, thermal=thermal)
              for name, program in programs.items()}
    major = traces["major"].measured
    stroke = float(np.max(major) - np.min(major))
    if not stroke > 0.0:
        raise ModelError(f"the plant's major loop does not move at {params.load.force_n:g} N "
                         "(stroke 0): no "
                         "score in % of it; the load is outside what the virtual spring lifts")
    result = {}
    for name, trace in traces.items():
        error = trace.predicted - trace.measured
        result[name] = {"rmse_pct": float(100 * np.sqrt(np.mean(error**2)) / stroke),
                        "max_pct": float(100 * np.max(np.abs(error)) / stroke)}
    return {"trajectories": result, "stroke": stroke, "load_n": params.load.force_n,
            "ambient_c": params.environment.ambient_c, "model": model.provenance.method,
            "input": model.input_kind if input_kind is None else input_kind}, traces


def prediction_differences(reference: tuple[dict, dict[str, Trace]],
                           other: tuple[dict, dict[str, Trace]]) -> dict[str, float]:
    """
    Return two models' RMS prediction difference per trajectory, % of the reference's stroke.

    ``reference`` and ``other``: ``evaluate``'s results on the same trajectories; how far apart
    two identifications of one spring predict (a campaign's pieces, a graph run's bag).
    """
    stroke = reference[0]["stroke"]

    def rms(name: str, trace: Trace) -> float:
        return float(np.sqrt(np.mean((other[1][name].predicted - trace.predicted) ** 2)))
    return {name: 100 * rms(name, trace) / stroke for name, trace in reference[1].items()}


def coverage_warnings(model: PreisachModel, load: float, temperatures_c: np.ndarray) -> list[str]:
    """Say what of a scoring lies outside what ``model`` was identified on: loads, grid."""
    warnings = []
    loads = [x for x in model.loads_n if x == x]
    if loads and not min(loads) <= load <= max(loads):
        warnings.append(f"load {load:g} is outside the model's loads "
                        f"({', '.join(f'{x:g}' for x in loads)}): "
                        "the nearest one's surface is extrapolated")
    low, high = float(np.min(temperatures_c)), float(np.max(temperatures_c))
    if low < model.nodes[0] - 3.0 or high > model.nodes[-1] + 3.0:
        warnings.append(f"temperatures {low:.1f}..{high:.1f} degC reach beyond the model's grid "
                        f"({model.nodes[0]:g}..{model.nodes[-1]:g} degC), where it is saturated")
    return warnings


def evaluate_on_bag(model: PreisachModel, bag: Path, load: float | None = None) -> dict:
    """
    Replay a recorded temperature history through ``model`` and score it.

    Replay a recorded temperature history through ``model`` (from saturation, as identification
    assumes) and score it against the recorded strain, in % of that bag's measured stroke.
    """
    from tentacle_model.identification import replay

    from .bag_identification import estimated_input, load_data

    if model.input_kind == "estimated":  # the bag's wire temperature, as identify made the model's
        data, extra = load_data(bag, load, extra=["/bench/power"])
        data = estimated_input(data, extra["series"], ThermalModel.load(_thermal_model_of(model)),
                               bag)
    else:
        data, _ = load_data(bag, load)
    predicted = replay(model, data)
    stroke = float(np.ptp(data.strain))
    if not stroke > 0.0:
        raise ModelError(f"{bag}: the recorded strain does not move (stroke 0): nothing to score "
                         "against")
    error = predicted - data.strain
    return {"bag": str(bag), "load": data.load_n, "samples": int(data.strain.size),
            "stroke": stroke,
            "rmse_pct": float(100.0 * np.sqrt(np.mean(error ** 2)) / stroke),
            "max_abs_pct": float(100.0 * np.max(np.abs(error)) / stroke),
            "bias_pct": float(100.0 * np.mean(error) / stroke),
            "warnings": coverage_warnings(model, data.load_n, data.temperature_c)}


def _thermal_model_of(model: PreisachModel) -> Path:
    """Return the thermal model an estimated-input model was identified with, else the shipped."""
    named = model.provenance.notes.get("input_estimate", {}).get("thermal_model")
    return Path(named) if named and Path(named).is_file() else DEFAULT_THERMAL_MODEL


def plot_evaluation(model: PreisachModel, traces: dict[str, Trace], out_dir: Path) -> list[Path]:
    """Model vs plant loops (figs. 3.5, 3.8), time series, and the FORC surface (fig. 3.1b)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, trace in traces.items():
        fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
        left.plot(trace.temperature_c, trace.measured, color="black", lw=1,
                  label="plant (encoder)")
        left.plot(trace.temperature_c, trace.predicted, color="tab:red", lw=1, label="model")
        left.set_xlabel(f"model input: {model.input_kind} (°C)")
        left.set_ylabel("strain")
        left.legend()
        left.grid(alpha=0.3)
        right.plot(trace.t, trace.measured, color="black", lw=1)
        right.plot(trace.t, trace.predicted, color="tab:red", lw=1)
        right.set_xlabel("time (s)")
        right.grid(alpha=0.3)
        fig.suptitle(f"{name}: {model.provenance.method} model vs virtual bench")
        fig.tight_layout()
        path = out_dir / f"{name}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)
    nodes = model.nodes
    forc = model.surfaces[0].forc
    a, b = np.meshgrid(nodes, nodes, indexing="ij")
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    ax.plot_surface(a, b, np.where(np.isnan(forc), np.nan, forc), cmap="viridis")
    ax.set_xlabel("alpha (°C)")
    ax.set_ylabel("beta (°C)")
    ax.set_zlabel("F")
    ax.set_title("FORC surface")
    path = out_dir / "forc_surface.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    written.append(path)
    return written
