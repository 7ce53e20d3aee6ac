"""
Model files: reading a ``tentacle-preisach`` file back, refusing every damaged field.

``PreisachModel.save`` writes the file (its ``to_dict``); ``load_model`` reads it, checking each
field's type, size and range and that the model predicts finite strains over its whole input,
so a file that loads is a model the controllers can use.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .documents import read_document
from .hysteresis import (FILE_FORMAT, FILE_VERSION, MODEL_INPUTS, DualPreisachModel, ModelError,
                         PreisachModel,
                         Provenance)


def _numbers(path: Path, field: str, value, *, nulls: bool = False) -> list[float]:
    """
    Read a JSON list of finite numbers; else ModelError naming the field.

    A JSON list of finite numbers (``null`` where ``nulls``, as NaN); else ModelError naming the
    field.
    """
    if not isinstance(value, list) or not value:
        raise ModelError(f"{path}: field '{field}' must be a non-empty list of numbers")
    out = []
    for index, item in enumerate(value):
        if item is None and nulls:
            out.append(math.nan)
        elif isinstance(item, bool) or not isinstance(item,
                                                      (int, float)) or not math.isfinite(item):
            raise ModelError(f"{path}: field '{field}'[{index}] must be a finite number, not "
                             f"{item!r}")
        else:
            out.append(float(item))
    return out


def _surfaces(path: Path, field: str, value, count: int, size: int) -> list[list[list[float]]]:
    """
    Read ``count`` lower-triangular ``size`` x ``size`` grids of finite numbers.

    ``count`` lower-triangular ``size`` x ``size`` grids of finite numbers (``null`` above the
    diagonal, where a FORC has no point).
    """
    if not isinstance(value, list) or len(value) != count:
        raise ModelError(f"{path}: field '{field}' must hold {count} surface(s), one per load")
    grids = []
    for k, grid in enumerate(value):
        if not isinstance(grid, list) or len(grid) != size:
            raise ModelError(f"{path}: field '{field}'[{k}] must have {size} rows, one per node")
        rows = [_numbers(path, f"{field}[{k}][{i}]", row, nulls=True) for i,
                row in enumerate(grid)]
        for i, row in enumerate(rows):
            if len(row) != size:
                raise ModelError(f"{path}: field '{field}'[{k}][{i}] must have {size} values")
            if any(math.isnan(v) for v in row[:i + 1]):
                raise ModelError(f"{path}: field '{field}'[{k}][{i}] has null on or below the "
                                 "diagonal")
        grids.append(rows)
    return grids


# The provenance notes the stack reads back (evaluation, the estimated input), by their JSON shape.
NOTE_SHAPES = {"input_estimate": dict, "held_out_rmse_pct": dict, "load_shift_by_branch": dict,
               "reversible_per_k": list}


def load_model(path: str | Path) -> PreisachModel:
    """
    Read a model file, refusing anything malformed with the file and field named.

    Read a model file; refuses other formats and versions, and any field that is missing,
    mistyped, the wrong size or not finite, with a message naming the file and the field. A model
    that loads predicts finite strains over its whole input range.
    """
    path = Path(path)
    if not path.exists():
        raise ModelError(f"{path}: model file not found")
    data = read_document(path, ModelError, "model file", FILE_FORMAT, (FILE_VERSION,),
                         "re-run ./tentacle identify")
    kind = data.get("kind")
    if kind not in ("preisach", "dual"):
        raise ModelError(f"{path}: unknown model kind {kind!r}")
    for field in ("nodes_c", "loads_n", "surfaces", "offsets", "interpolation"):
        if field not in data:
            raise ModelError(f"{path}: missing field '{field}'")
    nodes = _numbers(path, "nodes_c", data["nodes_c"])
    if len(nodes) < 2 or any(b <= a for a, b in zip(nodes, nodes[1:])):
        raise ModelError(f"{path}: field 'nodes_c' must be at least two increasing temperatures")
    single = isinstance(data["loads_n"], list) and len(data["loads_n"]) == 1
    loads = _numbers(path, "loads_n", data["loads_n"],
                     nulls=single)  # one unloaded surface: [null]
    if any(math.isfinite(x) and x <= 0.0 for x in loads):
        raise ModelError(f"{path}: field 'loads_n' must be positive forces, N")
    forc = _surfaces(path, "surfaces", data["surfaces"], len(loads), len(nodes))
    offsets = _numbers(path, "offsets", data["offsets"])
    tops = data.get("measured_tops")
    tops = None if tops is None else _numbers(path, "measured_tops", tops)
    if not isinstance(data["interpolation"], str):
        raise ModelError(f"{path}: field 'interpolation' must be a name")
    input_kind = data.get("input", "thermocouple")  # files written before the field: thermocouple
    if input_kind not in MODEL_INPUTS:
        raise ModelError(f"{path}: field 'input' must be one of {', '.join(MODEL_INPUTS)}, not "
                         f"{input_kind!r}")
    prov = data.get("provenance", {})
    if not isinstance(prov, dict) or not isinstance(prov.get("bags", []), list) \
            or not isinstance(prov.get("notes", {}), dict):
        raise ModelError(f"{path}: field 'provenance' must be an object with a list 'bags' and an "
                         "object 'notes'")
    for note, shape in NOTE_SHAPES.items():
        if note in prov.get("notes", {}) and not isinstance(prov["notes"][note], shape):
            raise ModelError(f"{path}: provenance note '{note}' must be a JSON {shape.__name__}")
    provenance = Provenance(str(prov.get("method", "?")), list(prov.get("bags", [])),
                            dict(prov.get("notes", {})))
    try:
        model = PreisachModel.from_forc(nodes, nodes, np.array(forc),
                                        None if len(loads) == 1 and math.isnan(loads[0])
                                        else loads, offsets, interpolation=data["interpolation"],
                                        provenance=provenance, measured_tops=tops)
        if "load_shift_k_per_load" in data:
            shift = _numbers(path, "load_shift_k_per_load", [data["load_shift_k_per_load"]])[0]
            reference = _numbers(path, "reference_load", [data.get("reference_load")])[0]
            model.set_load_shift(shift, reference)
        if kind == "dual":
            for field in ("heating_surfaces", "heating_top"):
                if field not in data:
                    raise ModelError(f"{path}: missing field '{field}'")
            heating = _surfaces(path, "heating_surfaces", data["heating_surfaces"], len(loads),
                                len(nodes))
            heating_top = _numbers(path, "heating_top", data["heating_top"])
            if len(heating_top) != len(loads):
                raise ModelError(f"{path}: field 'heating_top' must hold one strain per load "
                                 f"({len(loads)})")
            threshold = data.get("direction_threshold_c", 0.5)
            if isinstance(threshold, bool) or not isinstance(threshold, (int, float)) \
                    or not math.isfinite(threshold) or threshold < 0:
                raise ModelError(f"{path}: field 'direction_threshold_c' must be a finite number "
                                 ">= 0")
            model = DualPreisachModel(model, [np.array(h) for h in heating], heating_top,
                                      provenance, threshold)
        if "reversible_per_k" in data:
            per_k = _numbers(path, "reversible_per_k", data["reversible_per_k"])
            reference_c = _numbers(path, "reversible_reference_c",
                                   [data.get("reversible_reference_c")])[0]
            model.set_reversible(per_k, reference_c)
    except ModelError as error:
        message = str(error)
        raise ModelError(message if message.startswith(str(path))
                         else f"{path}: {message}") from None
    except (ValueError, TypeError,
            IndexError) as error:  # numbers the surfaces cannot be built from
        raise ModelError(f"{path}: {error}") from None
    _check_predicts_finite(path, model)
    model.input_kind = input_kind
    return model


def _check_predicts_finite(path: Path, model: PreisachModel) -> None:
    """Check a major loop at every load: finite strains, or the file is refused."""
    lo, hi = float(model.nodes[0]), float(model.nodes[-1])
    loop = np.concatenate([np.linspace(lo, hi, 40), np.linspace(hi, lo, 40)])
    with np.errstate(all="ignore"):
        for load in model.loads_n:
            probe = model.copy()
            probe.reset(lo)
            strains = probe.predict(loop,
                                    None if not math.isfinite(load) else np.full(loop.size, load))
            if not np.all(np.isfinite(strains)) or not np.all(np.abs(strains) < 1e6):
                raise ModelError(f"{path}: the model's strain is not finite over {lo:g}..{hi:g} "
                                 "degC "
                                 f"at {load:g} N (a surface, offset or top overflows)")
