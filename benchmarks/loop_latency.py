"""The tentacle's loop latency, measured where the bar means it: in real time, as on the hardware.

    ./tentacle exec python benchmarks/loop_latency.py [--seconds 150] [--runs 2] [--rate-factor 1]

Runs the tentacle's full graph (mock_driver, six axis_controller processes, reference
generator, recorder over DDS) on the cone of the bar under each controller (about 10
minutes in all), and prints the mock driver's loop latency over each whole run, p50 and
p99: from its publish of a /tentacle/joint_states sample to the first /duty_cycle command
stamped with that sample arriving back at the driver (wall time; bar p99 <= 5 ms). That is the issue's "joint_states stamp -> the
duty_cycle publish it caused" plus the command's own delivery, so a little stricter.

``--rate-factor`` above 1 shows what the same 2 cores do with that many times the
message rate (the demo's bench part runs faster than real time; the latency there is
the harness's, not the loop's).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from tentacle_bringup import TENTACLE_CONTROLLERS
from tentacle_experiments import (LATENCY_BAR_P99_MS, LEAD_S, TentacleRun,
                                                  run_tentacle)
from tentacle_control.tentacle_references import parse_tentacle_reference


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=LEAD_S + 30.0,
                        help=f"sim time per run, the {LEAD_S:g} s lead included (default: lead + 30 s)")
    parser.add_argument("--runs", type=int, default=2, help="runs per controller")
    parser.add_argument("--rate-factor", type=float, default=1.0)
    args = parser.parse_args()
    if not args.seconds > LEAD_S + 1.0:
        parser.error(f"--seconds must exceed the {LEAD_S:g} s lead")
    reference = parse_tentacle_reference("conical:20:60", lead_s=LEAD_S, hold_s=args.seconds - LEAD_S)
    print(f"loop latency, conical:20:60 for {args.seconds:g} s at {args.rate_factor:g}x real time "
          f"(bar: p99 <= {LATENCY_BAR_P99_MS:g} ms)")
    worst = 0.0
    with tempfile.TemporaryDirectory() as scratch:
        for controller in TENTACLE_CONTROLLERS:
            for run_index in range(args.runs):
                name = f"latency-{controller}-{run_index}"
                metrics = run_tentacle(TentacleRun(name, reference, controller, args.rate_factor),
                                       Path(scratch) / name)
                latency = metrics["latency_ms"]
                worst = max(worst, latency["p99"])
                print(f"  {controller:<11} run {run_index + 1}: p50 {latency['p50']:.2f} ms  p99 {latency['p99']:.2f} ms"
                      f"  ({metrics['controller_nodes']} controller processes)")
    print(f"worst p99 {worst:.2f} ms: bar {'met' if worst <= LATENCY_BAR_P99_MS else 'missed'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
