"""
A FORC campaign cut and resumed against the same campaign run through.

    ./tentacle exec python benchmarks/campaign_resume.py [--cut-fraction F] [--break-s S]

Records the FORC campaign at 2.5 N in process: uninterrupted; and cut at ``--cut-fraction`` of
its length (a power cut at hour 2 of 3), then, after ``--break-s`` at duty 0 on the same plant
(the same spring and battery, cooled), resumed from ``resume_point`` (the last saturating hold
that finished before the cut, played again). ``identify`` takes the two pieces as one
campaign; both models are run on ``evaluate-model``'s held-out trajectories and the bar is
their predictions' RMS difference, at most 0.1 % of the major-loop stroke on each. For scale, the
same campaign is run a second time with another seed of the sensor's noise and wander.
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import replace
from pathlib import Path

from tentacle_control.identification_schedules import program_holds, resume_point
from tentacle_experiments import (DEFAULT_METHOD, evaluate, identify, prediction_differences,
                                  run_experiment, trajectories)
from tentacle_model.bench import BenchPlant, load_bench_params

BAR_PCT = 0.1
LOAD_N = 2.5


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cut-fraction", type=float, default=2.0 / 3.0)
    parser.add_argument("--break-s", type=float, default=600.0,
                        help="the break between the cut and the resume, s (default 600)")
    parser.add_argument("--keep", default=None, help="folder for the bags (default: a temp dir)")
    args = parser.parse_args()
    folder = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="campaign_resume_"))
    folder.mkdir(parents=True, exist_ok=True)
    params = load_bench_params(None, load_n=LOAD_N)
    holds = program_holds("forc")
    duration = sum(hold.seconds for hold in holds)
    cut = args.cut_fraction * duration
    resume = resume_point(holds, cut)
    whole, again, first, second = (folder / name for name in
                                   ("forc_whole", "forc_whole_again", "forc_cut", "forc_resumed"))
    if not whole.exists():
        run_experiment("forc", params, whole)
    if not again.exists():  # the same spring another day: the sensor's noise and wander differ
        run_experiment("forc", replace(params, simulation=replace(
            params.simulation, seed=params.simulation.seed + 1)), again)
    plant = BenchPlant(params)
    if not first.exists() or not second.exists():
        run_experiment("forc", params, first, stop_at_s=cut, campaign="resume-benchmark",
                       plant=plant)
        plant.set_duty(0.0)
        plant.advance(args.break_s)
        run_experiment("forc", params, second, start_at_s=resume, campaign="resume-benchmark",
                       plant=plant)
    print(f"forc at {LOAD_N:g} N, {duration:.0f} s: cut at {cut:.0f} s, {args.break_s:.0f} s "
          f"break, resumed from {resume:.0f} s (the last saturating hold that finished)")
    programs = trajectories(params)
    scored = {label: evaluate(identify(bags, DEFAULT_METHOD), params, programs=programs)
              for label, bags in (("whole", [str(whole)]), ("again", [str(again)]),
                                  ("pieces", [str(first), str(second)]))}
    resumed = prediction_differences(scored["whole"], scored["pieces"])
    rerun = prediction_differences(scored["whole"], scored["again"])
    print(f"\n{'trajectory':14s} {'whole rmse %':>13s} {'pieces rmse %':>14s} "
          f"{'pieces vs whole %':>18s} {'rerun vs whole %':>17s} {'bar %':>6s}")
    for name in programs:
        print(f"{name:14s} {scored['whole'][0]['trajectories'][name]['rmse_pct']:13.3f} "
              f"{scored['pieces'][0]['trajectories'][name]['rmse_pct']:14.3f} "
              f"{resumed[name]:18.3f} {rerun[name]:17.3f} {BAR_PCT:6.1f}")
    met = all(value <= BAR_PCT for value in resumed.values())
    print(f"\nthe resumed campaign's model within {BAR_PCT} % of the stroke of the uninterrupted "
          f"one on every trajectory: {'MET' if met else 'NOT MET'}; the same campaign run twice "
          f"(another seed of the sensor noise and the thermocouple's wander) differs by up to "
          f"{max(rerun.values()):.3f} %")
    return 0 if met else 1


if __name__ == "__main__":
    raise SystemExit(main())
