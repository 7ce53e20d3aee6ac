"""
What limits the hysteresis model on held-out loops: the model or its input temperature.

    ./tentacle exec python benchmarks/model_input.py [--load 2.5] [--inputs
thermocouple,wire,observer,compensated]

Plays the FORC program of ``./tentacle experiment forc`` on the virtual bench in this
process, identifies the dual model (the default method) from it, and scores it on
``evaluate-model``'s held-out trajectories, feeding identification and evaluation alike
with one of:

- ``thermocouple``: the reading (what ``identify`` and ``evaluate-model`` use): lagging
  (junction, firmware average) and offset by the PWM's interference while the heater runs;
- ``wire``: the plant's true wire temperature, which no sensor gives: the model's own limit;
- ``observer``: the bench controllers' thermal observer (power, strain and the shipped thermal
  model, corrected by the thermocouple);
- ``compensated``: a sensor-model input stage on the reading: its lag undone by a lead
  (``--lag-s`` times the slope of a line fitted to the last ``--slope-window-s``, which keeps
  the derivative's noise from making reversals), less the PWM's interference
  (``--emi-c-per-a`` per ampere of on-current, relaxing as the plant's does). Its constants
  are bench.yaml's sensor constants, not identified: it shows what such a stage could win.

Prints RMSE and max error per trajectory in % of the major-loop stroke (single load, so
somewhat different from a MISO model's figures).
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from tentacle_control.identification_schedules import forc_program
from tentacle_control.thermal_guards import ThermalObserver
from tentacle_driver.virtual_firmware import bench_firmware, play_program, step_bench
from tentacle_model.bench import BenchParams, BenchPlant, BenchSample, load_bench_params
from tentacle_model.hysteresis import PreisachModel
from tentacle_experiments import trajectories
from tentacle_model.identification import LoadData, grid_nodes, identify_forc
from tentacle_model.thermal import DEFAULT_THERMAL_MODEL, ThermalModel

Reading = Callable[[BenchPlant, BenchSample], float]


@dataclass(frozen=True)
class InputStage:
    lag_s: float = 2.5
    slope_window_s: float = 2.0
    emi_c_per_a: float = 0.3


def compensated_reading(stage: InputStage, params: BenchParams) -> Reading:
    """Undo the thermocouple's lag and PWM interference (see the module doc)."""
    rate = params.sensors.sample_rate_hz
    size = max(3, int(round(stage.slope_window_s * rate)))
    times, values = np.zeros(size), np.zeros(size)
    count = [0]
    interference = [0.0]
    relax = 1.0 - math.exp(-1.0 / (rate * params.sensors.thermocouple_drift_time_constant_s))

    def read(plant: BenchPlant, s: BenchSample) -> float:
        k = count[0] % size
        times[k], values[k] = s.time_s, s.thermocouple_c
        count[0] += 1
        n = min(count[0], size)
        t, y = times[:n] - s.time_s, values[:n]
        if n >= 3:
            slope, level = np.polyfit(t, y, 1)  # level: the fitted line at this sample
        else:
            slope, level = 0.0, s.thermocouple_c
        # per A of on-current
        target = stage.emi_c_per_a * s.current_a / s.duty if s.duty > 0.0 else 0.0
        interference[0] += (target - interference[0]) * relax
        return float(level + stage.lag_s * slope - interference[0])
    return read


def make_reading(kind: str, params: BenchParams,
                 stage: InputStage = InputStage()) -> Callable[[], Reading]:
    """Return a factory of per-run readers: each run starts its own observer or input stage."""
    if kind == "compensated":
        return lambda: compensated_reading(stage, params)
    if kind == "thermocouple":
        return lambda: (lambda plant, s: s.thermocouple_c)
    if kind == "wire":
        return lambda: (lambda plant, s: plant.temperature_c)
    if kind != "observer":
        raise SystemExit(f"unknown input '{kind}' (thermocouple, wire, observer, compensated)")
    thermal = ThermalModel.load(DEFAULT_THERMAL_MODEL)

    def observer_reading() -> Reading:
        observer = ThermalObserver(thermal,
                                   3.0)  # the model's ambient, as the controllers by default
        last = [None]

        def read(plant: BenchPlant, s: BenchSample) -> float:
            length = float(thermal.length_m(plant.geometry.strain(s.encoder_counts)))
            dt = 0.0 if last[0] is None else s.time_s - last[0]
            if dt > 0.0:
                observer.predict(s.battery_v * s.current_a, length, dt)
            observer.correct(s.thermocouple_c, dt)
            last[0] = s.time_s
            return observer.estimate_c
        return read
    return observer_reading


def play(params: BenchParams, program, read: Reading, model: PreisachModel | None = None):
    """(t, input temperature, strain, duty, model prediction or NaN) at the firmware's rate."""
    plant = BenchPlant(params)
    firmware = bench_firmware(plant)
    if model is not None:
        model.reset(read(plant, step_bench(firmware, 0.0)))
    rows = []
    for sample in play_program(firmware,
                               program):  # one report per step, as the driver publishes it
        temperature = read(plant, sample)
        predicted = model.update(temperature, params.load.force_n) if model is not None else np.nan
        rows.append((plant.time_s, temperature, plant.geometry.strain(sample.encoder_counts),
                     sample.duty, predicted))
    return np.array(rows)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--load", type=float, default=2.5)
    parser.add_argument("--inputs", default="thermocouple,wire,observer,compensated")
    parser.add_argument("--seed", type=int, default=None,
                        help="the plant's noise seed (default: bench.yaml's)")
    defaults = InputStage()
    parser.add_argument("--lag-s", type=float, default=defaults.lag_s,
                        help="compensated: the lead, s")
    parser.add_argument("--slope-window-s", type=float, default=defaults.slope_window_s,
                        help="compensated: the slope's line-fit window, s")
    parser.add_argument("--emi-c-per-a", type=float, default=defaults.emi_c_per_a,
                        help="compensated: PWM interference per ampere of on-current, K/A")
    args = parser.parse_args()
    params = load_bench_params(None, load_n=args.load)
    if args.seed is not None:
        params = replace(params, simulation=replace(params.simulation, seed=args.seed))
    cooling, heating = forc_program()
    print(f"dual model from the FORC program at {args.load:g} N; held-out errors in % of the "
          "major-loop stroke")
    for kind in args.inputs.split(","):
        started = time.perf_counter()
        reader = make_reading(kind, params,
                              InputStage(args.lag_s, args.slope_window_s, args.emi_c_per_a))
        a = play(params, cooling + heating, reader())
        model = identify_forc([LoadData(args.load, a[:, 0], a[:, 1], a[:, 2], a[:, 3],
                                        f"{kind} input")],
                              grid_nodes(), dual=True)
        traces = {name: play(params, program, reader(), model.copy())
                  for name, program in trajectories(params).items()}
        stroke = float(np.ptp(traces["major"][:, 2]))
        cells = []
        for name, t in traces.items():
            error = t[:, 4] - t[:, 2]
            cells.append(f"{name} {100 * np.sqrt(np.mean(error**2)) / stroke:5.2f} / "
                         f"{100 * np.max(np.abs(error)) / stroke:5.1f}")
        print(f"  {kind:12s} rmse / max: " + "   ".join(cells)
              + f"   ({time.perf_counter() - started:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
