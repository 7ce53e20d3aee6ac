"""``tentacle calibrate-hall``: each Hall sensor's angle polynomial (thesis §4.2.2, fig. 4.4)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from tentacle_bag import BagError
from tentacle_model.hall import JOINT_NAMES, HallCalibration, read_points
from tentacle_model.outputs import check_output
from tentacle_model.tentacle import TentaclePlant, load_tentacle_params

from .commands import UsageError
from .hall_live import HallCalibrationError, Points, points_from_bag, run_live


def ask_operator(prompt: str) -> str:
    """Read the operator's answer from stdin (a script may pipe it); EOF ends the session."""
    print(prompt, end="", file=sys.stderr, flush=True)
    line = sys.stdin.readline()
    if not line:
        raise EOFError
    return line


def _points(args: argparse.Namespace, plant: TentaclePlant | None) -> tuple[Points, str]:
    """Return the calibration points of the source the arguments name, and its name."""
    sources = [name for name, given in (("--live", args.live), ("--bag", args.bag),
                                        ("--points", args.points), ("--virtual", args.virtual))
               if given]
    if len(sources) != 1:
        raise UsageError("give one of --live, --bag BAG, --points CSV or --virtual N"
                         + (f" (got {', '.join(sources)})" if sources else ""))
    if args.live or args.bag:
        if len(args.angles) < args.degree + 1:
            raise UsageError(f"--angles: {len(args.angles)} angle(s) cannot fix a degree-"
                             f"{args.degree} polynomial (give --degree {len(args.angles) - 1} "
                             "or more angles)")
    try:
        if args.live:
            record = Path(args.record) if args.record else None
            if record is not None and (record.exists()
                                       or record.with_name(record.name + ".partial").exists()):
                raise UsageError(f"--record {record}: already exists; a bag is never overwritten")
            axes = args.axes or list(JOINT_NAMES)
            points = run_live(args.angles, axes, args.average_s, args.still_v, record,
                              ask_operator)
            return points, (f"live, {len(args.angles)} angles per axis, {args.average_s:g} s "
                            "averages")
        if args.bag:
            points, lines = points_from_bag(args.bag, args.still_v)
            for line in lines:
                print(line, file=sys.stderr)
            return points, f"the holds of {args.bag}"
    except (HallCalibrationError, BagError) as error:
        raise UsageError(str(error)) from None
    if args.virtual:
        rng = np.random.default_rng(args.seed)
        return ({axis: plant.calibration_points(args.virtual, rng) for axis in JOINT_NAMES},
                f"virtual tentacle, {args.virtual} points")
    return read_points(args.points), args.points


def command_calibrate_hall(args: argparse.Namespace) -> int:
    """
    Fit each Hall sensor's angle polynomial from calibration points.

    The points come from a live session with the driver running (``--live``), its bag
    (``--bag``), a CSV (``--points``) or the virtual tentacle (``--virtual N``).
    """
    out = check_output(args.out, force=args.force)
    plant = TentaclePlant(load_tentacle_params(args.params)) if args.virtual \
        or args.check_virtual else None
    points, source = _points(args, plant)
    missing = [axis for axis in JOINT_NAMES if axis not in points]
    if missing:
        raise UsageError(f"no calibration points for {', '.join(missing)}"
                         + (" (--axes: a calibration file holds all six)" if args.axes else ""))
    try:
        coefficients = {axis: HallCalibration.fit(axis, *points[axis],
                                                  args.degree) for axis in JOINT_NAMES}
    except ValueError as error:
        raise UsageError(str(error)) from None
    calibration = HallCalibration(coefficients, f"{source}, degree {args.degree} least squares")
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
