"""
The fault matrix: each fault injected into a running bench loop, and what the safety layer did.

    ./tentacle exec python benchmarks/fault_matrix.py [--only NAME,NAME] [--json]

Runs every fault of ``tentacle_experiments.fault_injection`` (about 3 minutes): on the real path
(virtual_device running the firmware core on a pty, serial_driver, bench_pid, DDS) and, for the
host-side rules, on the mock driver. Prints fault | detected by | time to every heater at 0 at
the plant | peak wire temperature | samples lost | safe. ``--json`` prints one object
``{"rows": [{"fault", "safe", "time_to_safe_ms", "peak_wire_c", "samples_lost", ...}]}``.
Bars: every row safe, every heater at 0 within 1 s of the injection, no wire above 85 degC; the
constant-duty rows (0.5, 0.7 and 1.0 held from a cold wire at 2.0, 2.5 and 3.0 N, and a wire
settled warm at 0.08 or 0.12 then stepped to 1.0, in process; full duty through serial_driver) also
print the seconds the true wire spent above 85 degC (bar 0) and how often the heat came back after
the cut (bar 0: the cut latches).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from tentacle_experiments import FAULTS, PEAK_WIRE_BAR_C, TIME_TO_SAFE_BAR_MS, run_fault


def _number(value, digits: int = 1) -> str:
    return "-" if value is None or (isinstance(value,
                                               float)
                                    and math.isnan(value)) else f"{value:.{digits}f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--only", default="", help="comma-separated fault names (default: all)")
    parser.add_argument("--json", action="store_true", help="one JSON object instead of the table")
    args = parser.parse_args()
    names = [n.strip() for n in args.only.split(",") if n.strip()] or list(FAULTS)
    unknown = [n for n in names if n not in FAULTS]
    if unknown:
        parser.error(f"unknown fault(s) {', '.join(unknown)} (known: {', '.join(FAULTS)})")
    rows = []
    for name in names:
        rows.append(run_fault(name))
        if not args.json:
            print(f"  ran {name}", file=sys.stderr, flush=True)
    if args.json:
        clean = [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k,
                  v in row.items()} for row in rows]
        print(json.dumps({"rows": clean}))
        return 0
    print(f"{'fault':<46} {'detected by':<78} {'to safe ms':>10} {'peak wire C':>11} "
          f"{'>85 C s':>7} "
          f"{'reheats':>7} {'lost':>5}  safe")
    for row in rows:
        print(f"{row['fault']:<46} {row['detected_by']:<78} {_number(row['time_to_safe_ms']):>10} "
              f"{_number(row['peak_wire_c']):>11} {_number(row.get('seconds_above_85'), 2):>7} "
              f"{_number(row.get('reheats'), 0):>7} {row['samples_lost']:>5}  "
              f"{'yes' if row['safe'] else 'NO'}")
    failed = [row["fault"] for row in rows if not row["safe"]]
    print(f"bars: heaters at 0 within {TIME_TO_SAFE_BAR_MS:g} ms of the injection, no wire above "
          f"{PEAK_WIRE_BAR_C:g} degC; {len(rows) - len(failed)} of {len(rows)} rows safe"
          + (f"; not safe: {', '.join(failed)}" if failed else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
