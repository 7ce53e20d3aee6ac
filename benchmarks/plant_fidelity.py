"""
The virtual plant against the thesis's observations: one table, one row per observation.

    ./tentacle exec python benchmarks/plant_fidelity.py [--quick] [--params FILE]

Prints: thesis observation | thesis figure (section) | plant | within tolerance?, for the bench at
2.5 N and 22 degC (the load rows at 2.0 / 2.5 / 3.0 N) and the tentacle. ``--quick`` runs the
short version the test suite runs (shorter holds, no closed-loop rows). The experiments are in
``tentacle_experiments.plant_fidelity``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from tentacle_experiments import fidelity_rows, format_table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the test suite's short version")
    parser.add_argument("--params", type=Path, default=None,
                        help="a bench parameter YAML to hold to the thesis (default: bench.yaml)")
    args = parser.parse_args()
    started = time.monotonic()
    rows = fidelity_rows(quick=args.quick, params=args.params,
                         on_row=lambda row: print(f"  measured: {row.observation}", flush=True))
    print()
    print(format_table(rows))
    print(f"({time.monotonic() - started:.0f} s)")


if __name__ == "__main__":
    main()
