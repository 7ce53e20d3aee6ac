"""
Self-sensing on the virtual bench: the strain from the heater's resistance, and control on it.

    ./tentacle exec python benchmarks/self_sensing.py [--keep DIR] [--json]
        [--controllers pid,gs,ffb] [--no-graph]

Everything through the firmware core with its SENSE on (on-phase sampling, sensing pulses), into
bags, read back as ``./tentacle identify-self-sensing`` and ``evaluate-self-sensing`` read them:

1. ``strain_rmse_pct``: the model from the excitation program at 2.0, 2.5 and 3.0 N, scored
   against the encoder on ``evaluate-model``'s held-out trajectories (major, minor, random,
   fast and slow heating) at each load, each after a 60 s cold rest (the circuit's zero), in % of
   that load's major-loop stroke. Bar: 3 %.
2. ``feedback_ratio``: the 120 s sine at 2.5 N (the demo's sine-120) with each controller closed
   on the self-sensed strain, over the same controller on the encoder, both scored by the encoder
   (in process; pid also through the graph on the mock driver). gs and ffb use a hysteresis model
   identified from the FORC campaign at 2.5 N. Bar: 1.5.
3. ``sensitivity``: the 2.5 N major and random trajectories on a bench changed after the model
   was made: the circuit's resistance (contacts, wiring) +-5 %, the battery at 4.2 and 3.4 V, the
   room 5 K colder and warmer; each with the circuit's zero learnt on the cold rest (the
   compensation) and without. An aged spring is not in it: the plant has no fatigue model (no
   cited cycle-to-cycle drift of the transformation to build one on).

The tentacle's cone on resistance feedback is not measured: the virtual tentacle has no
per-channel current sense yet (PROTOCOL.md "Self-sensing" says what the hardware needs).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from tentacle_bag import SampleWriter, finish_bag
from tentacle_control.references import parse_reference
from tentacle_driver.protocol import SENSE_PULSE_PERIOD_S, SenseSettings
from tentacle_driver.virtual_firmware import bench_firmware
from tentacle_experiments import (BenchRun, identify, identify_self_sensing, read_resistance,
                                  run_bench, run_bench_inprocess, run_experiment, run_program,
                                  score, trajectories)
from tentacle_model.bench import BenchParams, BenchPlant, load_bench_params
from tentacle_model.self_sensing import SelfSensingModel

LOADS_N = (2.0, 2.5, 3.0)
STRAIN_BAR_PCT = 3.0
FEEDBACK_BAR = 1.5
REST_S = 60.0  # prepended to each held-out trajectory: the circuit's zero is learnt there
SENSE = SenseSettings(True, SENSE_PULSE_PERIOD_S)
SINE = ("sine-120", "sine:1.25:0.25:120", 20.0, 240.0)


def record(params: BenchParams, program: list[tuple[float, float]], bag: Path,
           label: str) -> Path:
    """Play ``program`` on a fresh plant of ``params`` through the sensing firmware."""
    if bag.exists():
        return bag
    plant = BenchPlant(params)
    bag.parent.mkdir(parents=True, exist_ok=True)
    partial = bag.with_name(bag.name + ".partial")
    recorder = SampleWriter(partial, {"experiment": label, "load_n": params.load.force_n,
                                      "finished": False}, self_sensing=True)
    try:
        run_program(bench_firmware(plant, sense=SENSE), program, recorder, label)
        recorder.write_info(plant.time_s, finished=True)
    finally:
        recorder.close()
    finish_bag(partial, bag)
    return bag


def held_out(params: BenchParams, folder: Path, names: list[str]) -> dict[str, Path]:
    """Record ``evaluate-model``'s trajectories ``names`` at ``params``, each after a cold rest."""
    programs = trajectories(params)
    load = params.load.force_n
    return {name: record(params, [(0.0, REST_S)] + programs[name],
                         folder / f"{name}_{load:g}N", f"held-out {name}") for name in names}


def stroke_of(bag: Path) -> float:
    strain = read_resistance(bag).strain
    return float(np.max(strain) - np.min(strain))


def strain_errors(model: SelfSensingModel, folder: Path) -> dict:
    names = ["major", "minor", "random", "fast_heating", "slow_heating"]
    out = {}
    for load in LOADS_N:
        bags = held_out(load_bench_params(load_n=load), folder, names)
        stroke = stroke_of(bags["major"])
        out[f"{load:g}"] = {name: round(score(model, read_resistance(bag), stroke,
                                              after_s=REST_S)["rmse_pct"], 3)
                            for name, bag in bags.items()}
    return out


def sensitivity(model: SelfSensingModel, folder: Path) -> dict:
    base = load_bench_params(load_n=2.5)
    e = base.electrical

    def electrical(**changes) -> BenchParams:
        return replace(base, electrical=replace(e, **changes))
    cases = {
        "none": base,
        "circuit +5 %": electrical(circuit_resistance_ohm=e.circuit_resistance_ohm * 1.05),
        "circuit -5 %": electrical(circuit_resistance_ohm=e.circuit_resistance_ohm * 0.95),
        # open-circuit 4.2 V (full) and 3.4 V (the table's 0.05 -> 0.10 rows, interpolated)
        "battery 4.2 V": electrical(state_of_charge=1.0),
        "battery 3.4 V": electrical(state_of_charge=0.05 + 0.05 * (3.4 - 3.30) / (3.45 - 3.30)),
        "ambient -5 K": replace(base, environment=replace(
            base.environment, ambient_c=base.environment.ambient_c - 5.0)),
        "ambient +5 K": replace(base, environment=replace(
            base.environment, ambient_c=base.environment.ambient_c + 5.0)),
    }
    names = ["major", "random"]
    stroke = stroke_of(held_out(base, folder, ["major"])["major"])
    out = {}
    for label, params in cases.items():
        case_dir = folder / label.replace(" ", "_").replace("%", "pct").replace("+", "p")
        case_dir.mkdir(exist_ok=True)
        bags = held_out(params, case_dir, names)
        out[label] = {mode: round(float(np.mean([score(model, read_resistance(bag), stroke,
                                                       circuit_zero=zero, after_s=REST_S)
                                                 ["rmse_pct"] for bag in bags.values()])), 3)
                      for mode, zero in (("compensated", True), ("uncompensated", False))}
    return out


def feedback(model_file: Path, hysteresis: Path | None, controllers: list[str], folder: Path,
             graph: bool) -> dict:
    name, spec, lead, hold = SINE
    reference = parse_reference(spec, lead_s=lead, hold_s=hold)
    out = {}
    for controller in controllers:
        needs = hysteresis if controller in ("gs", "ffb") else None
        rmse = {}
        for mode, sensed in (("encoder", None), ("self_sensing", model_file)):
            run = BenchRun(f"{name}-{controller}-{mode}", reference, controller, 2.5,
                           model_file=needs, self_sensing_model=sensed)
            target = folder / run.name
            if target.exists():
                rmse[mode] = json.loads((target / "metrics.json").read_text())["rmse"]
            else:
                rmse[mode] = run_bench_inprocess(run, target)["rmse"]
        out[f"{controller} {name}"] = {"encoder_rmse": round(rmse["encoder"], 5),
                                       "self_sensing_rmse": round(rmse["self_sensing"], 5),
                                       "ratio": round(rmse["self_sensing"] / rmse["encoder"], 3)}
    if graph:
        rmse = {}
        for mode, sensed in (("encoder", None), ("self_sensing", model_file)):
            run = BenchRun(f"{name}-pid-{mode}-graph", reference, "pid", 2.5, rate_factor=20.0,
                           self_sensing_model=sensed)
            target = folder / run.name
            rmse[mode] = json.loads((target / "metrics.json").read_text())["rmse"] \
                if target.exists() else run_bench(run, target)["rmse"]
        out[f"pid {name} (graph)"] = {"encoder_rmse": round(rmse["encoder"], 5),
                                      "self_sensing_rmse": round(rmse["self_sensing"], 5),
                                      "ratio": round(rmse["self_sensing"] / rmse["encoder"], 3)}
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--keep", default=None, help="folder for the bags and runs (reused)")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON only")
    parser.add_argument("--controllers", default="pid,gs,ffb")
    parser.add_argument("--no-graph", action="store_true", help="skip the graph's pid pair")
    args = parser.parse_args()
    folder = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="self_sensing_"))
    folder.mkdir(parents=True, exist_ok=True)
    controllers = [c for c in args.controllers.split(",") if c]

    def say(text: str) -> None:
        if not args.json:
            print(text, flush=True)

    bags = []
    for load in LOADS_N:
        bag = folder / f"excitation_{load:g}N"
        if not bag.exists():
            run_experiment("excitation", load_bench_params(load_n=load), bag, sense=SENSE)
        bags.append(str(bag))
    model_file = folder / "self_sensing.json"
    model = identify_self_sensing(bags)
    model.save(model_file)
    hysteresis = None
    if any(c in ("gs", "ffb") for c in controllers):
        hysteresis = folder / "preisach.json"
        if not hysteresis.exists():
            forc = folder / "forc_2.5N"
            if not forc.exists():
                run_experiment("forc", load_bench_params(load_n=2.5), forc)
            identify([str(forc)]).save(hysteresis)
    figures = {"strain_rmse_pct": strain_errors(model, folder / "held_out"),
               "feedback_ratio": feedback(model_file, hysteresis, controllers, folder / "runs",
                                          not args.no_graph),
               "sensitivity_rmse_pct": sensitivity(model, folder / "sensitivity"),
               "tentacle_cone": None,
               "folder": str(folder)}
    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    worst = max(v for per_load in figures["strain_rmse_pct"].values() for v in per_load.values())
    say("strain from the resistance, RMSE in % of the major-loop stroke (bar "
        f"{STRAIN_BAR_PCT:g} %):")
    for load, per in figures["strain_rmse_pct"].items():
        say(f"  {load} N: " + ", ".join(f"{k} {v:.2f}" for k, v in per.items()))
    say(f"  worst {worst:.2f} %: {'MET' if worst <= STRAIN_BAR_PCT else 'MISSED'}")
    say("feedback: encoder-measured RMSE on self-sensing / on the encoder (bar "
        f"{FEEDBACK_BAR:g}):")
    for key, value in figures["feedback_ratio"].items():
        say(f"  {key}: {value['self_sensing_rmse']:.4f} / {value['encoder_rmse']:.4f} = "
            f"{value['ratio']:.2f}x: {'MET' if value['ratio'] <= FEEDBACK_BAR else 'MISSED'}")
    say("sensitivity at 2.5 N (major and random), RMSE % of the stroke, compensated / not:")
    for label, value in figures["sensitivity_rmse_pct"].items():
        say(f"  {label}: {value['compensated']:.2f} / {value['uncompensated']:.2f}")
    say("tentacle cone on resistance feedback: not measured (no per-channel current sense in the "
        "virtual tentacle yet)")
    say(f"bags and runs in {folder}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
