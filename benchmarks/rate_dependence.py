"""
How much of the model's rate dependence is the thermocouple's lag.

How much of the hysteresis model's rate dependence is the thermocouple's lag (thesis fig. 3.15,
ch. 7)?

    ./tentacle exec python benchmarks/rate_dependence.py [--bags DIR] [--method least-squares]
[--grid-step K]

Records the demo's FORC bags (2.0, 2.5 and 3.0 N at 22 degC; or reuses those in ``--bags``,
e.g. a demo's output folder), identifies one MISO model from them twice, as
``./tentacle identify --input thermocouple`` and ``--input estimated`` do, and scores each on
``evaluate-model``'s held-out trajectories (major, minor, random, slow and fast heating) at
each load, fed what it was identified on (the estimate: the thermocouple without its lag and its
modelled PWM pickup). A third row per load feeds the estimated-input model the plant's true wire
temperature, which no sensor gives: what the model itself leaves.
Prints RMSE in % of the major-loop stroke, the bars for the estimated input (fast heating
<= 3 %, every other trajectory <= 2 %) and, per row, fast minus slow heating: the rate
dependence that is left. Then gs and ffb on the demo's step-up (1.0 -> 1.5, fig. 3.14a) and
120 s sine at 2.5 N, in process (``bench_inprocess``), with each model: the estimated-input
model is fed the thermal observer's live estimate. About 6 minutes (bags given).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from tentacle_experiments import BenchRun
from tentacle_experiments import run_bench_inprocess
from tentacle_experiments import EXPERIMENTS, IDENTIFICATION_LOADS
from tentacle_control.references import parse_reference
from tentacle_experiments import DEFAULT_METHOD, identify
from tentacle_experiments import evaluate, trajectories
from tentacle_model.bench import load_bench_params

from identification_methods import forc_bags

TRAJECTORIES = ("major", "minor", "random", "slow_heating", "fast_heating")
# Issue 21's bars for the estimated input, % of the stroke.
ESTIMATED_BARS_PCT = {"fast_heating": 3.0, "other": 2.0}


def bar_met(rows: dict) -> bool:
    return all(rows[name]["rmse_pct"] <= ESTIMATED_BARS_PCT.get(name, ESTIMATED_BARS_PCT["other"])
               for name in TRAJECTORIES)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--bags", default=None,
                        help="folder with forc_2N, forc_2.5N, forc_3N (recorded if missing)")
    parser.add_argument("--method", default=DEFAULT_METHOD)
    parser.add_argument("--grid-step", type=float, default=3.0,
                        help="identify's grid step, K (default 3, its own)")
    args = parser.parse_args()
    folder = Path(args.bags) if args.bags else Path(tempfile.mkdtemp(prefix="forc_bags_"))
    bags = forc_bags(folder)
    models = {}
    for input_kind in ("thermocouple", "estimated"):
        started = time.perf_counter()
        models[input_kind] = identify(bags, args.method, input_kind=input_kind,
                                      grid_step_c=args.grid_step)
        print(f"{args.method} on the {input_kind} input ({args.grid_step:g} K grid): identified "
              "in "
              f"{time.perf_counter() - started:.0f} s", flush=True)
    print(f"\n{'load N':>6s} {'model input':>13s} {'fed':>13s} "
          + " ".join(f"{n:>12s}" for n in TRAJECTORIES)
          + f" {'fast - slow':>12s}")
    verdicts = []
    for load in IDENTIFICATION_LOADS:
        params = load_bench_params(load_n=load)
        programs = trajectories(params)  # once per load, for the three rows
        for input_kind, fed in (("thermocouple", None), ("estimated", None),
                                ("estimated", "wire")):
            result, _ = evaluate(models[input_kind], params, input_kind=fed, programs=programs)
            rows = result["trajectories"]
            cells = " ".join(f"{rows[n]['rmse_pct']:12.2f}" for n in TRAJECTORIES)
            left = rows["fast_heating"]["rmse_pct"] - rows["slow_heating"]["rmse_pct"]
            verdict = ""
            if input_kind == "estimated" and fed is None:
                verdicts.append(bar_met(rows))
                verdict = ("   bar (fast <= 3, others <= 2): "
                           f"{'met' if verdicts[-1] else 'NOT met'}")
            print(f"{load:6.2f} {input_kind:>13s} {fed or input_kind:>13s} {cells} "
                  f"{left:12.2f}{verdict}", flush=True)
    print(f"\nestimated input, bars met at {sum(verdicts)} of {len(verdicts)} loads")
    compare_controllers(models, Path(tempfile.mkdtemp(prefix="rate_dependence_runs_")))
    return 0


def compare_controllers(models: dict, out: Path) -> None:
    """Run gs and ffb in process on the demo's step-up and 120 s sine, with each model."""
    files = {}
    for input_kind, model in models.items():
        files[input_kind] = out / f"model_{input_kind}.json"
        model.save(files[input_kind])
    print(f"\n{'controller':>10s} {'experiment':>10s} {'model input':>13s} {'rmse':>8s} "
          f"{'settling s':>10s} "
          f"{'overshoot %':>11s} {'peak degC':>9s} {'overheat':>8s}   (in process, 2.5 N, after "
          "the lead)")
    for controller in ("gs", "ffb"):
        for experiment in (e for e in EXPERIMENTS if e.name in ("step-up", "sine-120")):
            for input_kind, path in files.items():
                reference = parse_reference(experiment.spec, lead_s=experiment.lead_s,
                                            hold_s=experiment.hold_s)
                name = f"{experiment.name}_{controller}_{input_kind}"
                metrics = run_bench_inprocess(BenchRun(name, reference, controller,
                                                       model_file=path), out / name)
                settling = metrics["settling_time_s"][-1] if metrics["settling_time_s"] else None
                overshoot = metrics["overshoot_pct"][-1] if metrics.get("overshoot_pct") else None
                print(f"{controller:>10s} {experiment.name:>10s} {input_kind:>13s} "
                      f"{metrics['rmse_after_lead']:8.4f} "
                      f"{'-' if settling is None else f'{settling:.2f}':>10s} "
                      f"{'-' if overshoot is None else f'{overshoot:.1f}':>11s} "
                      f"{metrics['peak_temperature_c']:9.1f} "
                      f"{metrics['overheat_events']:8d}", flush=True)


if __name__ == "__main__":
    raise SystemExit(main())
