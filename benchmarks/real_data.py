"""
Models on real springs: import measured isobaric loops, identify, score on held-out loads.

    ./tentacle exec python benchmarks/real_data.py --data DIR [--train 50,100,200] [--json]

DIR holds ``filtered_data_<stress>MPa.txt`` tables (columns Temperature, Strain, Stress; tensile
strain that falls on heating), e.g. the Flexinol NiTi set in the project's shared data (see its
README for source and license; nothing of it is copied here). Each table goes through
``import-table`` (``--invert-strain``, the load the median of its Stress column, one sample per
second), the training loads through least-squares identification (the grid: their temperature
range, identify's default) in four variants (the load interpolations blend, shift and auto, and
auto with the reversible term), and every load, trained or held out, through ``evaluate-model
--bag``: RMSE, max |e| and bias in % of that loop's measured stroke.

Issue 20's bar: the held-out loads (150 and 172 MPa) each <= 2 % RMSE, each training load's own
loop <= 1 %.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
from pathlib import Path

from tentacle_experiments import identify
from tentacle_experiments import evaluate_on_bag
from tentacle_bag import import_table

HELD_OUT_BAR_PCT = 2.0
OWN_BAR_PCT = 1.0
VARIANTS = ("blend", "shift", "auto", "auto+reversible")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--data", required=True,
                        help="folder of filtered_data_<stress>MPa.txt tables")
    parser.add_argument("--train", default="50,100,200", help="stresses to identify from, MPa")
    parser.add_argument("--grid-step", type=float, default=3.0, help="identification grid step, K")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    tables = {float(m.group(1)): path for path in sorted(Path(args.data).glob("*.txt"))
              if (m := re.search(r"_(\d+(?:\.\d+)?)MPa\.txt$", path.name))}
    if not tables:
        print(f"real_data: no filtered_data_<stress>MPa.txt in {args.data}", file=sys.stderr)
        return 2
    train = [float(x) for x in args.train.split(",")]
    missing = [x for x in train if x not in tables]
    if missing:
        print(f"real_data: no table for {missing} MPa (have {sorted(tables)})", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as scratch:
        bags = {}
        for stress, path in tables.items():
            bags[stress] = Path(scratch) / f"{stress:g}MPa"
            import_table(path, bags[stress], temperature="Temperature", strain="Strain",
                         load_column="Stress",
                         load_unit="MPa", invert_strain=True)
        result = {"method": "least-squares", "variants": {}}
        for variant in VARIANTS:
            load_interpolation, _, reversible = variant.partition("+")
            model = identify([str(bags[s]) for s in train], "least-squares",
                             grid_step_c=args.grid_step,
                             load_interpolation=load_interpolation, reversible=bool(reversible))
            if variant == "blend":  # a shifted model's nodes are effective temperatures
                result["grid_c"] = [round(float(model.nodes[0]), 1),
                                    round(float(model.nodes[-1]), 1), args.grid_step]
            rows = {}
            for stress in sorted(tables):
                score = evaluate_on_bag(model, bags[stress])
                rows[f"{stress:g}"] = {"role": "train" if stress in train else "held out",
                                       **{k: round(score[k],
                                                   3) for k in ("rmse_pct", "max_abs_pct",
                                                                "bias_pct")}}
            held = [r["rmse_pct"] for r in rows.values() if r["role"] == "held out"]
            own = [r["rmse_pct"] for r in rows.values() if r["role"] == "train"]
            result["variants"][variant] = {
                "loads": rows, "shift_k_per_mpa": round(model.load_shift_k, 4),
                "reversible_per_k": [float(f"{x:.3g}") for x in model.reversible_per_k],
                "load_shift_by_branch": model.provenance.notes.get("load_shift_by_branch"),
                "held_out_choice": model.provenance.notes.get("held_out_rmse_pct"),
                "bar_met": all(x <= HELD_OUT_BAR_PCT for x in held)
                and all(x <= OWN_BAR_PCT for x in own)}
    if args.json:
        print(json.dumps(result))
        return 0
    beta0, alpha0, _ = result["grid_c"]
    print(f"least squares from {', '.join(f'{s:g}' for s in train)} MPa on {beta0:g}..{alpha0:g} "
          "degC, "
          f"{args.grid_step:g} K grid; % of each loop's measured stroke (rmse / max / bias)")
    variants = result["variants"]

    def title(variant: str) -> str:
        shift = variants[variant]["shift_k_per_mpa"]
        return f"{variant} ({shift:.3f} K/MPa)" if shift and "+" not in variant else variant

    print(f"  {'MPa':>6} {'role':<9}" + "".join(f" {title(v):>26}" for v in variants))
    for stress in variants["blend"]["loads"]:
        role = variants["blend"]["loads"][stress]["role"]
        cells = "".join(f" {r['rmse_pct']:>8.2f} {r['max_abs_pct']:>7.2f} {r['bias_pct']:>+7.2f}  "
                        "   "[:27]
                        for r in (variants[v]["loads"][stress] for v in variants))
        print(f"  {stress:>6} {role:<9}{cells}")
    choice = variants["auto"]["held_out_choice"]
    if choice:
        held_out = ", ".join(f"{x:.0f}" for x in choice["loads"])
        print(f"auto: held out {held_out} MPa in turn: blend {choice['blend']} %, shift "
              f"{choice['shift']} % "
              f"-> {choice['chosen']}")
    branches = variants["shift"]["load_shift_by_branch"]
    print(f"Clausius-Clapeyron slope by branch: heating {branches['heating']:.3f}, cooling "
          f"{branches['cooling']:.3f} "
          f"K/MPa (the model shifts both by {variants['shift']['shift_k_per_mpa']:.3f})")
    slopes = variants["auto+reversible"]["reversible_per_k"]
    print("reversible slope per training load, strain/K: " + ", ".join(f"{x:.3g}" for x in slopes))
    for variant, entry in variants.items():
        print(f"bar (held out <= {HELD_OUT_BAR_PCT:g} %, own <= {OWN_BAR_PCT:g} %), {variant}: "
              f"{'met' if entry['bar_met'] else 'missed'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
