"""
Why the virtual bench cools faster than the thesis's: each candidate sized, then the conflict.

    ./tentacle exec python benchmarks/cooling_fidelity.py [--data DIR] [--factors F,...]
        [--keep DIR]

The thesis's PID settles its step-down 1.5 -> 1.0 at 2.5 N in about 50 s, limited by cooling
(§3.4.2), and tracks a falling 1/120 Hz sine worse than a rising one (fig. 3.11a). The first
table sizes each candidate on the plant: where the cooling branch reaches strain 1.0 (against
the measured Flexinol branches in ``--data``, the folder of filtered_data_*MPa.txt, if given),
the latent heat, natural convection at a small excess, dry friction. The second holds the
still-air heat loss (``--factors``: multiples of the Churchill–Chu correlation, each with the
circuit resistance that keeps fig. 2.17a's 6.1 % duty at 40.7 degC) against every figure that
depends on it. The experiments are in ``tentacle_experiments.cooling_study``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from tentacle_experiments import (conflict_table, convection_rows, crossing_rows, format_table,
                                  friction_row, latent_rows, lumped_time_constants, major_loop,
                                  measure_variant, variant)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--data", type=Path, default=None,
                        help="folder of the Flexinol isobaric loops (filtered_data_*MPa.txt)")
    parser.add_argument("--factors", default="2.5,1.75,1,0.75",
                        help="still-air convection multiples to hold against the figures")
    parser.add_argument("--keep", type=Path, default=None,
                        help="write the variants' parameter files here (for demo --params)")
    args = parser.parse_args()
    started = time.monotonic()
    branch = major_loop()
    rows = [*crossing_rows(branch, args.data), *latent_rows(branch), *convection_rows(),
            friction_row()]
    print(format_table(rows))
    hot, near = lumped_time_constants()
    print(f"\nthe wire's sensible C/G (shipped plant): {hot:.1f} s at +20 K, {near:.1f} s at +2 K")
    print("\nthe heat loss against the figures that pin it (each circuit keeps fig. 2.17a):")
    with tempfile.TemporaryDirectory(prefix="cooling-") as tmp:
        folder = Path(tmp)
        files = args.keep if args.keep is not None else folder
        files.mkdir(parents=True, exist_ok=True)
        variants = [measure_variant(variant(float(f), folder=files), folder)
                    for f in args.factors.split(",")]
    print(conflict_table(variants))
    print(f"({time.monotonic() - started:.0f} s)")


if __name__ == "__main__":
    main()
