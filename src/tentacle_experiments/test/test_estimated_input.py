"""
``identify --input estimated`` on a real bag.

``identify --input estimated``: the wire's temperature reconstructed from a real bag's
thermocouple and power, the model file that says so, and its scoring on the bag.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from tentacle_bag import BagError
from tentacle_experiments import main
from tentacle_experiments import estimated_input, identify, load_data
from tentacle_bag import SampleWriter
from tentacle_control.identification_schedules import forc_program
from tentacle_experiments import run_program
from tentacle_experiments import evaluate_on_bag
from tentacle_bag import import_table
from tentacle_driver.virtual_firmware import bench_firmware
from tentacle_model.bench import BenchPlant, load_bench_params
from tentacle_model.hysteresis import ModelError
from tentacle_model.model_files import load_model
from tentacle_model.identification import IdentificationError
from tentacle_model.thermal import DEFAULT_THERMAL_MODEL, ThermalModel


@pytest.fixture(scope="module")
def forc_bag(tmp_path_factory):
    """Six FORCs at 2.5 N (about 50 min of bench time), with the wire's true temperature beside."""
    bag = tmp_path_factory.mktemp("estimated") / "forc"
    plant = BenchPlant(load_bench_params(load_n=2.5))
    recorder = SampleWriter(bag, {"experiment": "forc", "load_n": 2.5})
    wire: list[tuple[float, float]] = []  # (plant time, wire temperature)
    cooling, heating = forc_program(curves=6)
    try:
        run_program(bench_firmware(plant), cooling + heating, recorder, "forc",
                    on_sample=lambda p: wire.append((p.time_s, p.temperature_c)))
    finally:
        recorder.close()
    # plant time t is stamped start_ns + t: the wire on the bag's stamps, as seconds after its
    # origin
    return bag, recorder.start_ns, np.array(wire)


def test_the_reconstructed_input_is_closer_to_the_wire_than_the_thermocouple(forc_bag):
    bag, start_ns, wire = forc_bag
    data, extra = load_data(bag, None, extra=["/bench/power"])
    estimated = estimated_input(data, extra["series"], ThermalModel.load(DEFAULT_THERMAL_MODEL),
                                bag)
    assert estimated.temperature_c.shape == data.temperature_c.shape
    truth = np.interp(data.t, (start_ns - data.origin_ns) * 1e-9 + wire[:, 0], wire[:, 1])
    reading_rmse = float(np.sqrt(np.mean((data.temperature_c - truth) ** 2)))
    estimated_rmse = float(np.sqrt(np.mean((estimated.temperature_c - truth) ** 2)))
    assert estimated_rmse < 0.8 * reading_rmse, (estimated_rmse, reading_rmse)


def test_an_estimated_input_model_says_so_in_its_file_and_scores_on_its_bag(
        forc_bag, tmp_path, capsys):
    bag = forc_bag[0]
    out = tmp_path / "m.json"
    assert main(["identify", str(bag), "--input", "estimated", "--out", str(out)]) == 0
    written = json.loads(out.read_text())
    assert written["input"] == "estimated"
    assert written["provenance"]["notes"]["input_estimate"]["thermal_model"] \
        == str(DEFAULT_THERMAL_MODEL)
    model = load_model(out)
    assert model.input_kind == "estimated"
    score = evaluate_on_bag(model, bag)
    assert score["rmse_pct"] < 3.0, score
    assert identify([str(bag)]).input_kind == "thermocouple"  # the default stays the reading


def test_a_bag_without_power_a_bad_input_and_a_bad_file_are_refused_with_what_is_wrong(
        tmp_path, forc_bag):
    rows = np.column_stack([np.linspace(22.0, 70.0, 200), np.linspace(1.0, 1.6, 200)])
    table = tmp_path / "loop.txt"
    table.write_text("T e\n" + "\n".join(f"{t:.3f} {e:.4f}" for t, e in rows) + "\n")
    import_table(table, tmp_path / "table_bag", temperature="0", strain="1", load=2.5)
    with pytest.raises(BagError, match="needs /bench/power .* --input thermocouple"):
        identify([str(tmp_path / "table_bag")], input_kind="estimated")
    with pytest.raises(IdentificationError, match="unknown input 'wire'"):
        identify([str(tmp_path / "table_bag")], input_kind="wire")
    with pytest.raises(IdentificationError, match="--thermal-model is for --input estimated"):
        identify([str(tmp_path / "table_bag")], thermal_model=DEFAULT_THERMAL_MODEL)
    out = tmp_path / "m.json"
    assert main(["identify", str(forc_bag[0]), "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["input"] == "thermocouple"
    data["input"] = "the wire"
    out.write_text(json.dumps(data))
    with pytest.raises(ModelError,
                       match="m.json: field 'input' must be one of thermocouple, estimated"):
        load_model(out)
