"""
Whether the tentacle's controller survives the graph's latency tail (thesis §4.3).

    ./tentacle exec python benchmarks/tentacle_robustness.py [--seeds 6] [--share 0.2]
[--max-late-s 0.06]

Runs the demo's ``conical:20:60`` (after the experiments' lead) in process under ``pid`` and
``recommended`` (config/tentacle.yaml), first with every command at the next sample, then with
``--share`` of the commands up to ``--max-late-s`` late (``tentacle_inprocess.LateCommands``, one
seed per run): the latency a loaded 2-core machine gives the real-time graph, where a late
command can let an antagonistic pair snap from one stop to the other. Prints the mean RMSE over
x1 y1 x2 y2 per run, the mean and worst over the seeds, and recommended / pid. About 20 s a run.
"""

from __future__ import annotations

import argparse

import numpy as np
import yaml

from tentacle_bringup import share_config
from tentacle_bringup import TENTACLE_CONFIG, TENTACLE_CONTROLLERS, axis_parameters
from tentacle_experiments import LEAD_S
from tentacle_experiments import LateCommands, in_process_metrics
from tentacle_control.tentacle_references import parse_tentacle_reference


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=6)
    parser.add_argument("--share", type=float, default=0.2)
    parser.add_argument("--max-late-s", type=float, default=0.06)
    args = parser.parse_args()
    reference = parse_tentacle_reference("conical:20:60", lead_s=LEAD_S, hold_s=60.0)
    config = yaml.safe_load(share_config(TENTACLE_CONFIG).read_text())
    means = {}
    for controller in TENTACLE_CONTROLLERS:
        section = axis_parameters(config, controller, "x1")
        on_time = in_process_metrics(reference, section,
                                     label=f"{controller} on time")["mean_rmse_deg_x1y1x2y2"]
        late = [in_process_metrics(reference, section, label=f"{controller} seed {seed}",
                                   late=LateCommands(args.share, args.max_late_s,
                                                     seed))["mean_rmse_deg_x1y1x2y2"]
                for seed in range(1, args.seeds + 1)]
        means[controller] = float(np.mean(late))
        print(f"{controller:12s} on time {on_time:.3f} deg; {args.share:.0%} of commands up to "
              f"{args.max_late_s * 1e3:.0f} ms late: " + ", ".join(f"{x:.3f}" for x in late)
              + f" (mean {np.mean(late):.3f}, worst {max(late):.3f})", flush=True)
    print("recommended / pid with late commands, mean over seeds: "
          f"{means['recommended'] / means['pid']:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
