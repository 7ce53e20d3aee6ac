"""
``./tentacle identify-self-sensing`` and ``evaluate-self-sensing``: strain from the resistance.

The first fits ``tentacle_model.self_sensing``'s model on bags recorded with the driver's
self_sensing on (``bag_self_sensing``); the second scores a model on held-out bags against
their encoder, in % of the stroke the model was identified over at that load.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from tentacle_model.outputs import check_output
from tentacle_model.self_sensing import SelfSensingError, SelfSensingModel

from .bag_self_sensing import identify_self_sensing, read_all, score
from .commands import UsageError


def model_stroke(model: SelfSensingModel, load_n: float) -> float:
    """Return the strain span the model saw at ``load_n`` (the nearest fitted load's)."""
    fit = min(model.fits, key=lambda f: abs(f.load_n - load_n))
    low, high = (float(model.strain(r, 0.5 * sum(fit.temperature_c), fit.load_n))
                 for r in fit.resistance_ohm)
    return abs(high - low)


def command_identify_self_sensing(args: argparse.Namespace) -> int:
    out = check_output(args.out, force=args.force)
    try:
        model = identify_self_sensing(args.bags, temperature_input=not args.no_temperature,
                                      thermal_model=args.thermal_model)
    except SelfSensingError as error:
        raise UsageError(str(error)) from None
    model.save(out)
    rate = model.phase_rate
    print(f"self-sensing model from {len(model.bags)} bag(s): strain = c0 + c1 R"
          + (" + c2 T" if model.temperature_input else "") + "; resistance filter: random walk "
          f"{model.process_noise_ohm2_per_s:g} ohm^2/s"
          + (f", opened by the phase's rate ({rate.span_ohm * 1e3:.0f} mOhm over "
             f"{rate.latent_energy_j:.1f} J of latent heat)" if rate else "")
          + f" -> {out}", file=sys.stderr)
    for fit in model.fits:
        stroke = model_stroke(model, fit.load_n)
        c0, c1, c2 = fit.coefficients
        print(f"  {fit.load_n:g} N: c1 {c1:.4f} /ohm, c2 {c2:+.6f} /K over "
              f"{fit.resistance_ohm[0]:.4f}..{fit.resistance_ohm[1]:.4f} ohm; fit rmse "
              f"{100.0 * fit.rmse / stroke:.2f} % of the stroke; cold rest "
              f"{fit.cold_ohm:.4f} ohm at {fit.cold_reference_c:.1f} degC", file=sys.stderr)
    return 0


def command_evaluate_self_sensing(args: argparse.Namespace) -> int:
    try:
        model = SelfSensingModel.load(args.model)
        runs = read_all(args.bags)
    except SelfSensingError as error:
        raise UsageError(str(error)) from None
    results = {}
    for run in runs:
        result = score(model, run, model_stroke(model, run.load_n))
        result["load_n"] = run.load_n
        results[run.bag] = result
    if args.json:
        print(json.dumps({"model": args.model, "bags": results}, indent=2))
        return 0
    for bag, result in results.items():
        print(f"{bag} ({result['load_n']:g} N): rmse {result['rmse_pct']:.2f} %, max "
              f"{result['max_pct']:.2f} % of the stroke")
    print(f"mean rmse {np.mean([r['rmse_pct'] for r in results.values()]):.2f} % over "
          f"{len(results)} bag(s)")
    return 0
