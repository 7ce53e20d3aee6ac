"""
Which identification method predicts held-out loops best (the accuracy bar).

    ./tentacle exec python benchmarks/identification_methods.py [--bags DIR] [--methods ...]

Records the demo's FORC bags (2.0, 2.5 and 3.0 N at 22 degC; or reuses those in ``--bags``,
e.g. a demo's output folder), identifies one MISO model per method from all three, and
scores each on ``evaluate-model``'s held-out trajectories at the identification's own
loads, at loads between them, and at other ambients. Prints RMSE in % of the major-loop
stroke and, for the 2.5 N row, the bar: major <= 2 %, minor <= 5 %. About 5 minutes.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from tentacle_experiments import IDENTIFICATION_LOADS, record_forc_bag
from tentacle_experiments import DEFAULT_METHOD, METHODS, identify_histories, read_histories
from tentacle_experiments import ACCURACY_BARS_PCT, evaluate
from tentacle_model.bench import load_bench_params

CONDITIONS = ((2.5, 22.0), (2.0, 22.0), (3.0, 22.0), (2.2, 22.0), (2.8, 22.0), (2.5, 20.0),
              (2.5, 25.0))


def forc_bags(folder: Path) -> list[str]:
    bags = [folder / f"forc_{load:g}N" for load in IDENTIFICATION_LOADS]
    for bag, load in zip(bags, IDENTIFICATION_LOADS):
        if not bag.exists():
            print(f"recording {bag} ...", flush=True)
            record_forc_bag(bag, None, load, None)
    return [str(b) for b in bags]


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--bags", default=None,
                        help="folder with forc_2N, forc_2.5N, forc_3N (recorded if missing)")
    parser.add_argument("--methods", default=",".join(METHODS))
    args = parser.parse_args()
    folder = Path(args.bags) if args.bags else Path(tempfile.mkdtemp(prefix="forc_bags_"))
    histories = read_histories(forc_bags(folder))  # once for every method
    print(f"{'method':14s} {'load N':>6s} {'amb C':>5s} " + " ".join(f"{n:>12s}" for n in
          ("major", "minor", "random", "fast_heating", "slow_heating")))
    for method in args.methods.split(","):
        started = time.perf_counter()
        model = identify_histories(*histories, method)
        identified_s = time.perf_counter() - started
        for load, ambient in CONDITIONS:
            result, _ = evaluate(model, load_bench_params(load_n=load, ambient_c=ambient))
            rows = result["trajectories"]
            cells = " ".join(f"{rows[n]['rmse_pct']:12.2f}" for n in
                             ("major", "minor", "random", "fast_heating", "slow_heating"))
            verdict = ""
            if (load, ambient) == CONDITIONS[0]:
                met = all(rows[name]["rmse_pct"] <= bar for name, bar in ACCURACY_BARS_PCT.items())
                bars = ", ".join(f"{name} <= {bar:g}" for name, bar in ACCURACY_BARS_PCT.items())
                verdict = f"   bar ({bars}): {'met' if met else 'NOT met'}"
            print(f"{method:14s} {load:6.2f} {ambient:5.1f} {cells}{verdict}", flush=True)
        print(f"{method:14s} identified in {identified_s:.0f} "
              f"s{' (the default)' if method == DEFAULT_METHOD else ''}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
