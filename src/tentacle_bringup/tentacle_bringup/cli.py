"""Project commands behind ``./tentacle`` (demo, …). Errors exit 2 with one clear line."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from tentacle_bag import LOAD_UNITS, BagError, TableError
from tentacle_control.references import ReferenceError, parse_reference
from tentacle_model.bench import SATURATION_DUTY, load_bench_params
from tentacle_model.outputs import OutputError, check_output, write_text
from tentacle_model.parameters import ParameterError

from tentacle_model.hysteresis import MODEL_INPUTS, ModelError
from tentacle_model.model_files import load_model
from tentacle_model.identification import IdentificationError
from tentacle_model.thermal import ThermalModelError

from .bench_experiment import BenchRun, run_bench
from .identification import DEFAULT_METHOD, LOAD_INTERPOLATIONS
from .identification_experiments import FORC_CURVES
from .processes import GraphError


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
    from .controller_comparison import EXPERIMENTS, run_demo
    from .graphs import BENCH_CONTROLLERS

    known = {e.name: e for e in EXPERIMENTS}
    names = list(known) if not args.experiments else [n.strip() for n in args.experiments.split(",")]
    unknown = [n for n in names if n not in known]
    if unknown:
        raise UsageError(f"unknown experiment(s) {', '.join(unknown)} (known: {', '.join(known)})")
    controllers = list(BENCH_CONTROLLERS) if not args.controllers else [c.strip() for c in args.controllers.split(",")]
    bad = [c for c in controllers if c not in BENCH_CONTROLLERS]
    if bad:
        raise UsageError(f"unknown controller(s) {', '.join(bad)} (known: {', '.join(BENCH_CONTROLLERS)})")
    # Validate the inputs before anything starts.
    load_bench_params(args.params, load_n=2.5, ambient_c=args.ambient)
    if args.model is not None:
        load_model(args.model)
    out = writable_output(Path(args.out))
    for stale in ("summary.json", "report.md"):
        if (out / stale).exists():
            (out / stale).unlink()  # a stale report must not describe this run
    experiments = [known[n] for n in names]
    print(f"tentacle demo: {'the model from FORC experiments, then ' if args.model is None else ''}"
          f"{len(controllers)} controller(s) x {len(experiments)} experiment(s), "
          f"{'every run through the node graph' if args.full else 'every run in process, ffb load step through the node graph as well'}"
          f" -> {out}", file=sys.stderr)
    started = time.monotonic()
    report = run_demo(out, controllers=controllers, experiments=experiments,
                      model_file=Path(args.model) if args.model else None, rate_factor=args.rate_factor,
                      params_file=Path(args.params) if args.params else None, ambient_c=args.ambient,
                      lockstep_wait_s=0.0 if args.free_running else 0.05, full=args.full,
                      tentacle=not args.no_tentacle)
    summary = json.loads((out / "summary.json").read_text())
    estimated_runs = (summary.get("estimated_input") or {}).get("runs", [])
    bench_runs = summary["experiments"] + [check["graph"] for check in summary.get("graph_checks", [])] + estimated_runs
    for run in bench_runs:
        m = run["metrics"]
        settle = ", ".join("-" if x is None else f"{x:.1f}" for x in m["settling_time_s"]) or "-"
        latency = m.get("loop_latency") or {}
        loop = f", loop latency p99 {latency['p99_ms']:.2f} ms" if latency.get("p99_ms") is not None else ""
        loop += ", estimated-input model" if run in estimated_runs else ""
        print(f"  {run['name']:<14} {run['controller']:<4} rmse {m['rmse']:.4f} (after the lead "
              f"{m['rmse_after_lead']:.4f})  settling [s] {settle}  "
              f"peak {m['peak_temperature_c']:.1f} degC  overheat events {m['overheat_events']}  "
              f"({run.get('path', 'graph')}{loop})", file=sys.stderr)
    if "tentacle" in summary:
        for controller, m in summary["tentacle"]["runs"].items():
            rmse = ", ".join(f"{a} {v['rmse_deg']:.2f}" for a, v in m["axes"].items())
            p99 = m["latency_ms"]["p99"]
            latency = f"latency p99 {p99:.2f} ms" if math.isfinite(p99) else "in process"
            print(f"  tentacle cone  {controller:<11} rmse deg {rmse}  {latency}  "
                  f"overheat {m['overheat_events']}  MOSFET limit {m['mosfet_limit_events']}", file=sys.stderr)
        print(f"  tentacle cone: recommended / pid = {summary['tentacle']['ratio_recommended_to_pid']:.2f}x",
              file=sys.stderr)
    if "tentacle" in summary:  # every bag of the demo, the tentacle's too
        from .controller_comparison import timeline_checks, timeline_summary
        summary["bag_timelines"] = timeline_summary(timeline_checks(
            bench_runs, summary["identification"], summary["tentacle"]["runs"]))
        write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    timelines = summary["bag_timelines"]
    print(f"  bags: {timelines['bags']}, the largest duration deviation from its experiment's span "
          f"{timelines['max_duration_deviation_pct']} %; "
          + ("; ".join(timelines["problems"]) if timelines["problems"] else "every one starts at a real time"),
          file=sys.stderr)
    print(f"done in {time.monotonic() - started:.0f} s: {report} (tables, bars, plots), summary.json, "
          "one folder per run (bag/, metrics.json, plot)", file=sys.stderr)
    return 0


def command_bench_experiment(args: argparse.Namespace) -> int:
    from .graphs import BENCH_CONTROLLERS

    args.rate_factor = 30.0 if args.rate_factor is None else args.rate_factor
    args.controller = args.controller or "pid"
    if args.controller not in BENCH_CONTROLLERS:
        raise UsageError(f"unknown controller '{args.controller}' (known: {', '.join(BENCH_CONTROLLERS)})")
    if args.model is not None:
        load_model(args.model)  # refuse a bad model file before anything starts
    load_bench_params(args.params, load_n=args.load, ambient_c=args.ambient)
    lead = min(20.0, 0.25 * args.duration)
    reference = parse_reference(args.reference, lead_s=lead, hold_s=max(args.duration - lead, 1.0)
                                if args.reference.startswith("sine") else
                                max((args.duration - lead) / max(len(parse_reference(args.reference).levels) - 1, 1), 1.0))
    out = Path(args.out)
    writable_output(out.parent if str(out.parent) else Path("."))
    if args.load_profile is not None:
        parse_reference(args.load_profile)  # refuse a malformed profile before anything starts
    run = BenchRun(out.name, reference, args.controller, args.load, args.ambient, args.rate_factor,
                   Path(args.params) if args.params else None, model_file=Path(args.model) if args.model else None,
                   load_profile=args.load_profile)
    if args.in_process:
        from .bench_inprocess import run_bench_inprocess
        metrics = run_bench_inprocess(run, out)
    else:
        metrics = run_bench(run, out)
    if args.json:
        print(json.dumps(metrics, indent=2))
    else:
        print(f"{args.controller} on {args.reference} at {args.load:g} N: rmse {metrics['rmse']:.4f}, settling "
              f"{metrics['settling_time_s']}, cooling bound {metrics['cooling_bound_s']} -> {out}", file=sys.stderr)
    return 0


def command_tentacle_experiment(args: argparse.Namespace) -> int:
    from tentacle_control.references import ReferenceError
    from tentacle_control.tentacle_references import parse_tentacle_reference

    from .graphs import TENTACLE_CONTROLLERS
    from .tentacle_experiment import LEAD_S, TentacleRun, run_tentacle

    args.controller = args.controller or "recommended"  # the default carries the thermal guard
    if args.controller not in TENTACLE_CONTROLLERS:
        raise UsageError(f"unknown tentacle controller '{args.controller}' (known: {', '.join(TENTACLE_CONTROLLERS)})")
    if not (math.isfinite(args.rate_factor) and 0.5 <= args.rate_factor <= 20.0):
        raise UsageError("--rate-factor: the tentacle runs at 0.5 .. 20x real time")
    lead = LEAD_S
    if not args.duration > lead + 1.0:
        raise UsageError(f"--duration must exceed the {lead:g} s lead")
    try:
        probe = parse_tentacle_reference(args.reference)
        steps = max(len(probe.levels_rad) - 1, 1)
        hold = args.duration - lead if probe.kind == "conical" else (args.duration - lead) / steps
        reference = parse_tentacle_reference(args.reference, lead_s=lead, hold_s=hold)
    except ReferenceError as error:
        raise UsageError(str(error)) from None
    out = Path(args.out)
    writable_output(out.parent if str(out.parent) else Path("."))
    run = TentacleRun(out.name, reference, args.controller, args.rate_factor,
                      Path(args.params) if args.params else None)
    metrics = run_tentacle(run, out)
    if args.json:
        print(json.dumps(metrics, indent=2))
    else:
        rmse = ", ".join(f"{a} {m['rmse_deg']:.2f}" for a, m in metrics["axes"].items())
        print(f"{args.controller} on {args.reference}: rmse deg {rmse}; latency p99 {metrics['latency_ms']['p99']} ms; "
              f"overheat {metrics['overheat_events']}, MOSFET limit {metrics['mosfet_limit_events']} -> {out}",
              file=sys.stderr)
    return 0


def mount_tentacle_spring(params, tentacle_yaml: str):
    """The bench with a tentacle spring (``tentacle_yaml``'s spring, transformation and thermal
    sections) in place of its own: how a user measures the springs of a build that has no
    thermocouple, to identify the thermal model its controllers' guard runs on."""
    from dataclasses import replace

    from tentacle_model.tentacle import DEFAULT_TENTACLE_PARAMETERS, load_tentacle_params

    tentacle = load_tentacle_params(tentacle_yaml or DEFAULT_TENTACLE_PARAMETERS)
    return replace(params, spring=tentacle.spring, transformation=tentacle.transformation, thermal=tentacle.thermal)


def command_experiment(args: argparse.Namespace) -> int:
    from .identification_experiments import EXPERIMENTS, run_experiment

    if args.kind == "bench":
        return command_bench_experiment(args)
    if args.in_process:
        raise UsageError(f"--in-process runs bench experiments only (not '{args.kind}': "
                         + ("the tentacle runs through its graph)" if args.kind == "tentacle" else
                            "the identification experiments need no graph anyway)"))
    if args.kind == "tentacle":
        args.rate_factor = 2.0 if args.rate_factor is None else args.rate_factor
        return command_tentacle_experiment(args)
    if args.kind not in EXPERIMENTS:
        raise UsageError(f"unknown experiment '{args.kind}' (known: bench, tentacle, {', '.join(EXPERIMENTS)})")
    if args.curves is not None and args.kind != "forc":
        raise UsageError(f"--curves is for the forc experiment (not '{args.kind}')")
    params = load_bench_params(args.params, load_n=args.load, ambient_c=args.ambient)
    if args.spring_from is not None:
        params = mount_tentacle_spring(params, args.spring_from)
    out = Path(args.out)
    if out.exists():
        raise UsageError(f"--out {out}: already exists; a bag is never overwritten")
    writable_output(out.parent if str(out.parent) else Path("."))
    started = time.monotonic()
    try:
        result = run_experiment(args.kind, params, out, args.saturation_duty, args.hold_scale,
                                curves=args.curves or FORC_CURVES)
    except ValueError as error:
        raise UsageError(str(error)) from None
    print(f"{args.kind} at {params.load.force_n:g} N, ambient {params.environment.ambient_c:g} degC: "
          f"{result.duration_s:.0f} s of bench time in {time.monotonic() - started:.0f} s -> {out}", file=sys.stderr)
    for key, value in result.notes.items():
        print(f"  {key}: {value}", file=sys.stderr)
    return 0


def command_identify(args: argparse.Namespace) -> int:
    from .identification import identify, load_interpolation_summary

    out = check_output(args.out, force=args.force)
    started = time.monotonic()
    model = identify(args.bags, args.method, load_n=args.load, input_kind=args.input,
                     thermal_model=args.thermal_model, grid_step_c=args.grid_step,
                     beta0_c=args.beta0, alpha0_c=args.alpha0, interpolation=args.interpolation,
                     load_interpolation=args.load_interpolation, reversible=args.reversible)
    model.save(out)
    loads = ", ".join("-" if x != x else f"{x:g} N" for x in model.loads_n)
    print(f"{args.method} model ({model.input_kind} input) from {len(model.provenance.bags)} bag(s) at {loads} on "
          f"{len(model.nodes)} nodes ({model.nodes[0]:g}..{model.nodes[-1]:g} degC) in "
          f"{time.monotonic() - started:.0f} s -> {out}", file=sys.stderr)
    if len(model.loads_n) > 1 and args.method == "least-squares":
        print(f"  between loads: {load_interpolation_summary(model)}", file=sys.stderr)
    return 0


def command_identify_thermal(args: argparse.Namespace) -> int:
    from .identification import find_bags, identify_thermal

    out = check_output(args.out, force=args.force)
    model = identify_thermal(args.bags, ambient_c=args.ambient, l0_m=args.l0, sensor_average_s=args.sensor_average)
    model.save(out, [str(b) for b in find_bags(args.bags)])
    print(f"thermal model (eq. E.8): a = {model.a_w_per_k_m:.4f} W/(K m), b = {model.b_w_per_k:.5f} W/K, "
          f"Te = {model.ambient_c:.2f} degC, rmse {model.rmse_c:.2f} degC over {model.points} steady states; "
          f"C = {model.heat_capacity_j_k:.3f} J/K (+{model.latent_heat_capacity_j_k:.3f} latent in "
          f"{model.transformation_low_c:g}..{model.transformation_high_c:g} degC), "
          f"sensor lag {model.sensor_time_constant_s:.2f} s, "
          + (f"PWM pickup {model.pickup_c_per_a:.3f} degC/A over {model.pickup_time_constant_s:.1f} s, "
             if model.pickup_c_per_a > 0.0 else "no PWM pickup (no probes in the bags: thermal-pulses records them), ")
          + f"dynamic rmse {model.dynamic_rmse_c:.2f} degC -> {out}", file=sys.stderr)
    return 0


def command_evaluate_model(args: argparse.Namespace) -> int:
    from .model_evaluation import coverage_warnings, evaluate, evaluate_on_bag, plot_evaluation

    model = load_model(args.model)
    if args.bag:
        result = evaluate_on_bag(model, Path(args.bag), args.load)
        for warning in result["warnings"]:
            print(f"[tentacle] warning: {warning}", file=sys.stderr)
        if args.json:
            print(json.dumps(result, indent=2, allow_nan=False))
        else:
            print(f"{args.model} on {args.bag} at {result['load']:g} ({result['samples']} samples): rmse "
                  f"{result['rmse_pct']:.2f} %, max {result['max_abs_pct']:.1f} %, bias {result['bias_pct']:+.2f} % "
                  f"of the {result['stroke']:.4g} measured stroke")
        return 0
    params = load_bench_params(args.params, load_n=args.load, ambient_c=args.ambient)
    for warning in coverage_warnings(model, params.load.force_n, list(model.nodes)):
        print(f"[tentacle] warning: {warning} (the virtual bench at {params.load.force_n:g} N)", file=sys.stderr)
    result, traces = evaluate(model, params)
    if args.plots:
        plots = plot_evaluation(model, traces, Path(args.plots))
        result["plots"] = [str(p) for p in plots]
    if args.json:
        print(json.dumps(result, indent=2, allow_nan=False))
    else:
        print(f"{args.model} ({result['model']}) at {result['load_n']:g} N, ambient {result['ambient_c']:g} degC; "
              f"errors in % of the {result['stroke']:.3f} major-loop stroke:")
        for name, row in result["trajectories"].items():
            print(f"  {name:<13} rmse {row['rmse_pct']:6.2f} %   max {row['max_pct']:6.1f} %")
    return 0


def command_import_table(args: argparse.Namespace) -> int:
    """``import-table FILE ...``: a measured table as a bag that identify and evaluate-model read."""
    from tentacle_bag import import_table

    info = import_table(args.file, args.out, temperature=args.temperature, strain=args.strain, time_column=args.time,
                        period_s=args.period, load=args.load, load_column=args.load_column,
                        load_unit=args.load_unit, invert_strain=args.invert_strain)
    print(f"{info['samples']} samples of {args.file} at {info['load']:g} {info['load_unit']} -> {args.out}",
          file=sys.stderr)
    for assumption in info["assumptions"]:
        print(f"  assumed: {assumption}", file=sys.stderr)
    return 0


def command_bag(args: argparse.Namespace) -> int:
    """``bag recover DIR``: a complete bag from an interrupted recording."""
    from tentacle_bag import recover_bag

    partial = Path(args.bag)
    name = partial.name[:-len(".partial")] if partial.name.endswith(".partial") else partial.name + ".recovered"
    out = Path(args.out) if args.out else partial.with_name(name)
    result = recover_bag(partial, out)
    span = (result.end_ns - result.start_ns) / 1e9
    print(f"recovered {result.messages} messages over {span:.3f} s -> {result.path}"
          + (f" (the torn end dropped: {result.lost_tail})" if result.lost_tail else ""), file=sys.stderr)
    for dropped in result.dropped:
        print(f"  dropped: {dropped}", file=sys.stderr)
    return 0


def command_calibrate_hall(args: argparse.Namespace) -> int:
    """Fit each Hall sensor's angle polynomial from calibration points (thesis §4.2.2, fig. 4.4)."""
    import numpy as np

    from tentacle_model.hall import JOINT_NAMES, HallCalibration, read_points
    from tentacle_model.tentacle import TentaclePlant, load_tentacle_params

    out = check_output(args.out, force=args.force)
    plant = TentaclePlant(load_tentacle_params(args.params)) if args.virtual or args.check_virtual else None
    if args.virtual:
        rng = np.random.default_rng(args.seed)
        points = {axis: plant.calibration_points(args.virtual, rng) for axis in JOINT_NAMES}
    elif args.points:
        points = read_points(args.points)
    else:
        raise UsageError("give --points CSV (axis,angle_deg,volts) or --virtual N")
    missing = [axis for axis in JOINT_NAMES if axis not in points]
    if missing:
        raise UsageError(f"no calibration points for {', '.join(missing)}")
    try:
        coefficients = {axis: HallCalibration.fit(axis, *points[axis], args.degree) for axis in JOINT_NAMES}
    except ValueError as error:
        raise UsageError(str(error)) from None
    source = (f"{args.points or f'virtual tentacle, {args.virtual} points'}, degree {args.degree} least squares")
    calibration = HallCalibration(coefficients, source)
    calibration.save(out)
    for axis in JOINT_NAMES:
        volts, angles = points[axis]
        residual = np.degrees(calibration.angle_rad(axis, volts) - angles)
        line = f"{axis}: {len(volts)} points, rms residual {np.sqrt(np.mean(residual**2)):.3f} deg"
        if plant is not None:  # the true curve is known: the error over the whole range
            grid = np.radians(np.linspace(-plant.params.sections.joint_limit_deg,
                                          plant.params.sections.joint_limit_deg, 241))
            error = np.degrees(calibration.angle_rad(axis, plant.hall.voltage(grid)) - grid)
            line += f", max error over the range {np.max(np.abs(error)):.3f} deg"
        print(line, file=sys.stderr)
    print(f"-> {out} (pass it as hall_calibration_file to the driver)", file=sys.stderr)
    return 0


def number(low: float, high: float, *, integer: bool = False, low_open: bool = False):
    """An argparse type: a finite number (an integer with ``integer``) in [low, high] (``low_open``:
    (low, high]); anything else is refused before any process starts, with the range it takes."""
    kind = "an integer" if integer else "a number"
    bounds = f"{'(' if low_open else '['}{low:g}, {high:g}]"

    def parse(text: str) -> float | int:
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {kind}") from None
        if not math.isfinite(value) or value < low or value > high or (low_open and value == low):
            raise argparse.ArgumentTypeError(f"{text} is outside {bounds}")
        return value
    return parse


AMBIENT_C = number(-40.0, 80.0)
LOAD_N = number(0.0, 100.0, low_open=True)
RATE_FACTOR = number(0.0, 1000.0, low_open=True)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="./tentacle", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="thesis chapter 3 on the virtual bench: model, every controller, report.md")
    demo.add_argument("--out", default="demo_out", help="output directory (default: demo_out)")
    demo.add_argument("--experiments", default="",
                      help="comma-separated subset of step-up, step-down, incremental, sine-120, sine-240, "
                           "sine-120-2.0N, sine-120-3.0N, disturbance")
    demo.add_argument("--controllers", default="", help="comma-separated subset of pid,gs,ffb")
    demo.add_argument("--model", default=None, help="use this model file instead of identifying one")
    demo.add_argument("--ambient", type=AMBIENT_C, default=None, help="ambient temperature, degC")
    demo.add_argument("--params", default=None, help="plant parameter YAML (default: the shipped bench.yaml)")
    demo.add_argument("--rate-factor", type=RATE_FACTOR, default=30.0,
                      help="at most this many sim seconds per wall second (default 30; in lockstep with the "
                           "controller about 20 are reached on 2 cores)")
    demo.add_argument("--full", action="store_true",
                      help="every bench run through the node graph and the tentacle's in real time through it "
                           "(about 20 minutes on 2 cores; the default runs the load step through the graph and "
                           "the rest in process, about 5)")
    demo.add_argument("--no-tentacle", action="store_true",
                      help="skip the chapter-4 part (the tentacle's cone under pid and recommended)")
    demo.add_argument("--free-running", action="store_true",
                      help="do not wait for the controller's answer to each sample (faster, less faithful)")
    demo.set_defaults(func=command_demo)

    exp = sub.add_parser("experiment", help="an identification experiment on the virtual bench, to a bag")
    exp.add_argument("kind", help="bench | tentacle | forc | pwm-grid | excitation | forc-temperature | thermal-pulses")
    exp.add_argument("--load", type=LOAD_N, default=2.5, help="hanging load, N (default 2.5)")
    exp.add_argument("--ambient", type=AMBIENT_C, default=None, help="ambient temperature, degC")
    exp.add_argument("--params", default=None, help="plant parameter YAML")
    exp.add_argument("--out", required=True, help="bag directory (bench: experiment folder) to create")
    exp.add_argument("--controller", default=None, help="bench: pid (default) | gs | ffb; tentacle: recommended "
                     "(default: the thesis's law with a thermal guard on every wire and MOSFET) | pid")
    exp.add_argument("--model", default=None, help="bench: hysteresis model file (gs needs one)")
    exp.add_argument("--reference", default="step:1.0:1.5", help="bench: step:A:B | steps:A:B:STEP | levels:V1:V2:... | sine:C:AMP:PERIOD_S; tentacle (degrees): sway:x:-25:25 | incremental:x:-30:30:10 | conical:CONE_DEG:PERIOD_S")
    exp.add_argument("--duration", type=number(0.0, 86400.0, low_open=True), default=120.0, help="bench: experiment length, s")
    exp.add_argument("--rate-factor", type=RATE_FACTOR, default=None, help="sim seconds per wall second (bench: at most; default 30, ffb at most 10; tentacle: default 2)")
    exp.add_argument("--json", action="store_true", help="bench: print the metrics as JSON")
    exp.add_argument("--in-process", action="store_true",
                     help="bench: the plant, the driver's guard and the controller's loop in this process, no DDS "
                          "(same parameters, bag and metrics; for tuning; ffb's model answers at once)")
    exp.add_argument("--spring-from", default=None, metavar="TENTACLE_YAML",
                     help="identification experiments: mount this tentacle parameter file's spring on the bench "
                          "('' = the shipped config/tentacle.yaml), to measure a build without a thermocouple")
    exp.add_argument("--saturation-duty", type=number(0.0, 1.0, low_open=True), default=SATURATION_DUTY,
                     help=f"identification experiments: the duty that saturates the spring (default "
                          f"{SATURATION_DUTY:g}, the thesis's bench spring, E.2); the programs scale to it")
    exp.add_argument("--hold-scale", type=number(0.0, 100.0, low_open=True), default=1.0,
                     help="identification experiments: every hold this many times longer, for a spring that "
                          "settles slower than the thesis's (~7 s; the tentacle's 1.25 mm spring: ~4)")
    exp.add_argument("--curves", type=number(2, 50, integer=True), default=None,
                     help=f"forc: reversal curves per branch (default {FORC_CURVES}); fewer is a quicker, coarser campaign")
    exp.add_argument("--load-profile", default=None,
                     help="bench: load in N over the run through the ODrive torque path, e.g. levels:2.5:3.0:2.5 "
                          "(the reference's lead, then equal holds)")
    exp.set_defaults(func=command_experiment)

    ident = sub.add_parser("identify", help="a hysteresis model from bags")
    ident.add_argument("bags", nargs="+", help="bag directories, .mcap files or folders of them; BAG:LOAD gives "
                       "that bag's load (else its /experiment/info's, else --load)")
    ident.add_argument("--method", default=DEFAULT_METHOD,
                       help="least-squares (default, measured best) | dual (the thesis's, eq. 3.4) | forc")
    ident.add_argument("--load", type=LOAD_N, default=None, help="load of bags without /experiment/info, N")
    ident.add_argument("--grid-step", type=number(0.0, 40.0, low_open=True), default=3.0, help="grid step, K (default 3)")
    ident.add_argument("--beta0", type=number(-40.0, 200.0), default=None,
                       help="martensite saturation, degC (default: least squares the highest of the histories' "
                            "minimum temperatures, forc/dual 25)")
    ident.add_argument("--alpha0", type=number(-40.0, 200.0), default=None,
                       help="austenite saturation, degC (default: least squares the lowest of the histories' "
                            "maximum temperatures, forc/dual 64)")
    ident.add_argument("--interpolation", default=None, help="bicubic | density | bilinear (eq. 3.1)")
    ident.add_argument("--load-interpolation", choices=LOAD_INTERPOLATIONS, default=None,
                       help="least squares, between loads: blend the strains, shift the loop by the "
                            "Clausius-Clapeyron slope of the bags, or auto (the default: the better on each interior "
                            "load held out; shift with two loads)")
    ident.add_argument("--reversible", action="store_true",
                       help="least squares: fit a strain linear in temperature besides the hysteresis (thermal "
                            "expansion, elastic stretch: a measured strain that falls while heating)")
    ident.add_argument("--input", choices=MODEL_INPUTS, default="thermocouple",
                       help="the model's temperature: the thermocouple's reading (default), or the wire's, "
                            "estimated from the thermocouple and /bench/power over the whole bag with a thermal "
                            "model (the thermocouple lags the wire by seconds: fast heating looks like rate "
                            "dependence); controllers then feed it their thermal observer's estimate")
    ident.add_argument("--thermal-model", default=None,
                       help="--input estimated: the thermal model file (default: the shipped thermal_bench.json)")
    ident.add_argument("--out", required=True, help="model file to write (JSON)")
    ident.add_argument("--force", action="store_true", help="replace an existing --out file")
    ident.set_defaults(func=command_identify)

    thermal = sub.add_parser("identify-thermal", help="the thermal model of eq. E.8 from PWM-grid bags")
    thermal.add_argument("bags", nargs="+")
    thermal.add_argument("--ambient", type=AMBIENT_C, default=None, help="Te, degC (default: from the cold holds)")
    thermal.add_argument("--l0", type=number(0.0, 1.0, low_open=True), default=0.040, help="spring length at saturated austenite, m")
    thermal.add_argument("--sensor-average", type=number(0.0, 60.0), default=2.5,
                         help="the firmware's running mean over the thermocouple, s (default 2.5: "
                              "25 readings of the 10 Hz KMeter, eq. 2.27)")
    thermal.add_argument("--out", required=True, help="thermal model file to write (JSON)")
    thermal.add_argument("--force", action="store_true", help="replace an existing --out file")
    thermal.set_defaults(func=command_identify_thermal)

    hall = sub.add_parser("calibrate-hall", help="the Hall sensors' angle polynomials from calibration points")
    hall.add_argument("--points", default=None, help="CSV of axis,angle_deg,volts rows")
    hall.add_argument("--virtual", type=number(0, 100_000, integer=True), default=0, help="take N points from the virtual tentacle instead")
    hall.add_argument("--check-virtual", action="store_true",
                      help="also report the error against the virtual tentacle's true sensor curve")
    hall.add_argument("--degree", type=number(1, 10, integer=True), default=5, help="polynomial degree (the thesis: 3 through 4 points)")
    hall.add_argument("--seed", type=number(0, 2**32 - 1, integer=True), default=1, help="--virtual: noise seed")
    hall.add_argument("--params", default=None, help="tentacle parameter YAML (--virtual, --check-virtual)")
    hall.add_argument("--out", required=True, help="calibration JSON to write")
    hall.add_argument("--force", action="store_true", help="replace an existing --out file")
    hall.set_defaults(func=command_calibrate_hall)

    evaluate = sub.add_parser("evaluate-model", help="a model against held-out trajectories on the plant, "
                              "or against a recorded bag (--bag)")
    evaluate.add_argument("model")
    evaluate.add_argument("--bag", default=None, help="replay this bag's temperatures and score its strain instead")
    evaluate.add_argument("--load", type=LOAD_N, default=None, help="load, N (default: the plant file's)")
    evaluate.add_argument("--ambient", type=AMBIENT_C, default=None, help="ambient, degC")
    evaluate.add_argument("--params", default=None, help="plant parameter YAML")
    evaluate.add_argument("--plots", default=None, help="folder for the PNG plots")
    evaluate.add_argument("--json", action="store_true", help="print the result as JSON")
    evaluate.set_defaults(func=command_evaluate_model)

    table = sub.add_parser("import-table", help="a measured table (text or .mat) as a bag identify reads")
    table.add_argument("file", help="whitespace- or comma-separated text (a header row is optional), or .mat")
    table.add_argument("--temperature", required=True, help="temperature column, degC: a header name or 0-based index")
    table.add_argument("--strain", required=True, help="strain column (dimensionless)")
    table.add_argument("--time", default=None, help="time column, s (default: one sample per --period)")
    table.add_argument("--period", type=number(0.0, 86400.0, low_open=True), default=None,
                       help="sample period without a time column, s (default 1)")
    table.add_argument("--load", type=number(0.0, 1e6, low_open=True), default=None, help="the load of every sample")
    table.add_argument("--load-column", default=None, help="a column with the load (its median is the bag's)")
    table.add_argument("--load-unit", choices=LOAD_UNITS, default="N", help="N (a force) or MPa (a stress)")
    table.add_argument("--invert-strain", action="store_true",
                       help="store (column maximum - value): tensile data whose strain falls on heating")
    table.add_argument("--out", required=True, help="bag directory to create")
    table.set_defaults(func=command_import_table)

    bag = sub.add_parser("bag", help="bag tools: recover an interrupted recording")
    bag.add_argument("action", choices=["recover"])
    bag.add_argument("bag", help="the interrupted recording (its <name>.partial directory, or the .mcap file)")
    bag.add_argument("--out", default=None, help="bag directory to create (default: the name without .partial)")
    bag.set_defaults(func=command_bag)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (UsageError, ParameterError, ReferenceError, BagError, GraphError, ModelError,
            IdentificationError, TableError, ThermalModelError, OutputError) as error:
        print(f"\n[tentacle] error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\n[tentacle] interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
