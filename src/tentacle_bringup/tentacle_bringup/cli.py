"""Project commands behind ``./tentacle`` (demo, …). Errors exit 2 with one clear line."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from tentacle_control.references import ReferenceError, parse_reference
from tentacle_model.bench import load_bench_params
from tentacle_model.parameters import ParameterError

from .bags import BagError
from .bench_experiment import BenchRun, run_bench
from .graph import GraphError

# The thesis's bench PID experiments at 2.5 N (§3.4.2): name -> (spec, lead_s, hold_s).
DEMO_EXPERIMENTS: dict[str, tuple[str, float, float]] = {
    "step-up": ("step:1.0:1.5", 30.0, 30.0),
    "step-down": ("step:1.5:1.0", 30.0, 120.0),
    "incremental": ("steps:0.9:1.5:0.1", 20.0, 25.0),
    "sine-120": ("sine:1.25:0.25:120", 20.0, 240.0),
}


class UsageError(Exception):
    pass


def writable_output(path: Path) -> Path:
    """Create ``path`` if needed and prove it writable, or raise UsageError saying why."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".tentacle-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as error:
        raise UsageError(f"--out {path}: not writable ({error.strerror})") from None
    return path


def command_demo(args: argparse.Namespace) -> int:
    names = list(DEMO_EXPERIMENTS) if not args.experiments else [n.strip() for n in args.experiments.split(",")]
    unknown = [n for n in names if n not in DEMO_EXPERIMENTS]
    if unknown:
        raise UsageError(f"unknown experiment(s) {', '.join(unknown)} (known: {', '.join(DEMO_EXPERIMENTS)})")
    # Validate the plant parameters before anything starts.
    load_bench_params(args.params, load_n=args.load, ambient_c=args.ambient)
    out = writable_output(Path(args.out))
    summary_path = out / "summary.json"
    if summary_path.exists():
        summary_path.unlink()  # a stale summary must not describe this run
    print(f"tentacle demo: {len(names)} bench PID experiment(s) at {args.load:g} N, "
          f"{args.rate_factor:g}x real time -> {out}", file=sys.stderr)
    experiments = []
    started = time.monotonic()
    for name in names:
        spec, lead_s, hold_s = DEMO_EXPERIMENTS[name]
        reference = parse_reference(spec, lead_s=lead_s, hold_s=hold_s)
        run = BenchRun(name, reference, "pid", args.load, args.ambient, args.rate_factor,
                       Path(args.params) if args.params else None)
        metrics = run_bench(run, out / name)
        experiments.append({"name": name, "dir": name, "controller": "pid", "reference": spec,
                            "load_n": args.load, "metrics": metrics})
        settle = ", ".join("-" if s is None else f"{s:.1f}" for s in metrics["settling_time_s"]) or "-"
        print(f"  {name:<12} rmse {metrics['rmse']:.4f}  max |e| {metrics['max_abs_error']:.3f}  "
              f"settling [s] {settle}  peak {metrics['peak_temperature_c']:.1f} degC  "
              f"overheat events {metrics['overheat_events']}", file=sys.stderr)
    temporary = summary_path.with_suffix(".json.partial")
    temporary.write_text(json.dumps({"experiments": experiments}, indent=2) + "\n")
    os.replace(temporary, summary_path)
    print(f"done in {time.monotonic() - started:.0f} s: {summary_path} and one folder per experiment "
          "(bag/, metrics.json, plot)", file=sys.stderr)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="./tentacle", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="the thesis's bench PID experiments on the virtual bench")
    demo.add_argument("--out", default="demo_out", help="output directory (default: demo_out)")
    demo.add_argument("--experiments", default="", help=f"comma-separated subset of {', '.join(DEMO_EXPERIMENTS)}")
    demo.add_argument("--load", type=float, default=2.5, help="hanging load, N (default 2.5)")
    demo.add_argument("--ambient", type=float, default=None, help="ambient temperature, degC")
    demo.add_argument("--params", default=None, help="plant parameter YAML (default: the shipped bench.yaml)")
    demo.add_argument("--rate-factor", type=float, default=20.0, help="sim seconds per wall second (default 20)")
    demo.set_defaults(func=command_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (UsageError, ParameterError, ReferenceError, BagError, GraphError) as error:
        print(f"\n[tentacle] error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\n[tentacle] interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
