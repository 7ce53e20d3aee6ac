"""
A damaged model file is refused with a ModelError naming the file and the field.

A damaged model file is refused with a ModelError naming the file and the field, or loads as a
model that predicts finite strains: never a TypeError, never a NaN strain behind a success.
"""

from __future__ import annotations

import copy
import json
import math
import random

import numpy as np
import pytest

from tentacle_model.forc_surface import forc_from_density
from tentacle_model.hysteresis import DualPreisachModel, ModelError, PreisachModel
from tentacle_model.model_files import load_model

NODES = np.arange(25.0, 64.0 + 1e-9, 3.0)
FORC = forc_from_density(NODES, lambda a,
                         b: 0.004 * np.exp(-((a - 44.0) ** 2 + (b - 36.0) ** 2) / 60.0))


def dual_model_dict() -> dict:
    cooling = PreisachModel.from_forc(NODES, NODES, np.stack([FORC, 1.2 * FORC]),
                                      loads_n=[2.0, 3.0],
                                      offset=[0.9, 0.85], measured_tops=[1.5, 1.55])
    return DualPreisachModel(cooling, [FORC.copy(), 1.2 * FORC], [1.5, 1.55]).to_dict()


BAD_VALUES = [None, "x", [], {}, True, -1.0, math.nan, math.inf, 1e300]
FIELDS = ["kind", "interpolation", "nodes_c", "loads_n", "surfaces", "offsets", "measured_tops",
          "heating_surfaces", "heating_top", "direction_threshold_c", "provenance"]


def mutations() -> list[tuple[str, object]]:
    """Return (what, how) pairs: a field replaced, shortened or with one element spoiled."""
    out = [(f"{field} = {value!r}", (field, value)) for field in FIELDS for value in BAD_VALUES]
    out += [(f"{field} missing", (field, KeyError)) for field in FIELDS]
    out += [(f"{field} one short", (field, "short")) for field in
            ("nodes_c", "loads_n", "surfaces", "offsets", "measured_tops", "heating_surfaces",
             "heating_top")]
    for path, value in [(("surfaces", 0, 5, 2), "x"), (("surfaces", 0, 5, 2), math.nan),
                        (("surfaces", 1, 5, 2), 1e300), (("surfaces", 0, 5, 5), None),
                        (("heating_surfaces", 0, 7, 1), math.inf),
                        (("heating_surfaces", 1, 3), [1.0]),
                        (("nodes_c", 3), 1.0), (("loads_n", 1), 1.0), (("offsets", 0), math.nan),
                        (("heating_top", 1), -math.inf), (("measured_tops", 0), "1.5")]:
        out.append((f"{'.'.join(map(str, path))} = {value!r}", (path, value)))
    return out


def apply(data: dict, how) -> dict:
    data = copy.deepcopy(data)
    where, value = how
    if isinstance(where, str):
        if value is KeyError:
            data.pop(where, None)
        elif value == "short":
            data[where] = data[where][:-1]
        else:
            data[where] = value
        return data
    target = data
    for key in where[:-1]:
        target = target[key]
    target[where[-1]] = value
    return data


def assert_refused_or_finite(path) -> None:
    try:
        model = load_model(path)
    except ModelError as error:
        assert str(path) in str(error), error
        return
    lo, hi = float(model.nodes[0]), float(model.nodes[-1])
    for load in model.loads_n:
        load = None if not math.isfinite(load) else load
        model.reset(lo)
        strains = [model.update(t, load) for t in np.linspace(lo, hi, 30)]
        assert np.all(np.isfinite(strains)), f"{path} loaded and predicts {strains}"
        low, high = model.saturation_strains(load)
        assert math.isfinite(model.inverse(0.5 * (low + high),
                                           load)), f"{path}: the inverse is not finite"


def test_the_intact_file_loads(tmp_path):
    path = tmp_path / "model.json"
    path.write_text(json.dumps(dual_model_dict()))
    assert isinstance(load_model(path), DualPreisachModel)


@pytest.mark.parametrize("what, how", mutations(), ids=[m[0] for m in mutations()])
def test_a_damaged_field_is_refused_or_harmless(tmp_path, what, how):
    path = tmp_path / "model.json"
    path.write_text(json.dumps(apply(dual_model_dict(), how)))
    assert_refused_or_finite(path)


def test_random_byte_flips_are_refused_or_harmless(tmp_path):
    original = json.dumps(dual_model_dict()).encode()
    rng = random.Random(7)
    for trial in range(150):
        spoiled = bytearray(original)
        for _ in range(rng.randint(1, 4)):
            spoiled[rng.randrange(len(spoiled))] = rng.randrange(256)
        path = tmp_path / f"flip{trial}.json"
        path.write_bytes(bytes(spoiled))
        assert_refused_or_finite(path)


def two_load_model() -> PreisachModel:
    return PreisachModel.from_forc(NODES, NODES, np.stack([FORC, 1.2 * FORC]), loads_n=[2.0, 3.0],
                                   offset=[0.9, 0.85])


def shifted(model: PreisachModel) -> PreisachModel:
    model.set_load_shift(4.0, 2.0)
    return model


def with_reversible(model: PreisachModel) -> PreisachModel:
    model.set_reversible([-2e-3, -1e-3], 25.0)
    return model


@pytest.mark.parametrize("build, field, kept", [
    (shifted, "load_shift_k_per_load", lambda m: m.load_shift_k == 4.0),
    (shifted, "reference_load", lambda m: m.load_shift_k == 4.0),
    (with_reversible, "reversible_per_k", lambda m: m.reversible_per_k == [-2e-3, -1e-3]),
    (with_reversible, "reversible_reference_c", lambda m: m.reversible_per_k == [-2e-3, -1e-3]),
])
@pytest.mark.parametrize("value", BAD_VALUES + [KeyError])
def test_a_damaged_load_shift_or_reversible_term_is_refused_or_harmless(
        tmp_path, build, field, kept, value):
    data = build(two_load_model()).to_dict()
    path = tmp_path / "model.json"
    path.write_text(json.dumps(data))
    assert kept(load_model(path))  # intact: the field is kept
    path.write_text(json.dumps(apply(data, (field, value))))
    assert_refused_or_finite(path)
