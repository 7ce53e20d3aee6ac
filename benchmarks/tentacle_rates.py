"""
The tentacle's cone at every speed, under each controller.

The tentacle's cone at every speed: in process, through the graph faster than real time (in
lockstep) and in real time, under each controller.

    ./tentacle exec python benchmarks/tentacle_rates.py [--rates 1,2] [--controllers
pid,recommended]

Prints the mean RMSE over x1 y1 x2 y2 of conical:20:60 (one period after the 120 s lead, the
demo's) for each path, and beside them the in-process loop with its reference held 0, 12.5 and
25 ms behind each sample (a graph's controller holds the generator's last 40 Hz tick): the spread
the loop itself has, for one reference, from when the reference arrives. A figure of the graph
is as good as the in-process one when it falls inside that spread.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import yaml

from tentacle_bringup import TENTACLE_CONFIG, TENTACLE_CONTROLLERS, axis_parameters, share_config
from tentacle_control.tentacle_references import parse_tentacle_reference
from tentacle_experiments import LEAD_S, TentacleRun, in_process_metrics, run_tentacle

DELAYS_S = (0.0, 0.0125, 0.025)
SCORE = "mean_rmse_deg_x1y1x2y2"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--rates", default="1,2", help="rate factors of the graph runs")
    parser.add_argument("--controllers", default=",".join(TENTACLE_CONTROLLERS))
    args = parser.parse_args()
    reference = parse_tentacle_reference("conical:20:60", lead_s=LEAD_S, hold_s=60.0)
    config = yaml.safe_load(share_config(TENTACLE_CONFIG).read_text())
    print(f"conical:20:60 after a {LEAD_S:g} s lead: mean RMSE x1 y1 x2 y2 (deg)", flush=True)
    with tempfile.TemporaryDirectory() as scratch:
        for controller in args.controllers.split(","):
            section = axis_parameters(config, controller, "x1")
            spread = [in_process_metrics(reference, section, reference_delay_s=delay)[SCORE]
                      for delay in DELAYS_S]
            print(f"  {controller:<11} in process, reference 0 / 12.5 / 25 ms behind: "
                  + " / ".join(f"{value:.3f}" for value in spread), flush=True)
            for rate in (float(r) for r in args.rates.split(",")):
                name = f"{controller}-{rate:g}x"
                metrics = run_tentacle(TentacleRun(name, reference, controller, rate),
                                       Path(scratch) / name)
                inside = min(spread) <= metrics[SCORE] <= max(spread)
                how = "real time" if rate == 1.0 else "lockstep"
                print(f"  {controller:<11} graph {rate:g}x ({how}): {metrics[SCORE]:.3f}  "
                      f"p99 {metrics['latency_ms']['p99']:.2f} ms  "
                      f"({'inside' if inside else 'outside'} the in-process spread)", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
