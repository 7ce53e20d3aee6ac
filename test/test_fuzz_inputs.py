"""
Fuzz: seeded byte-level mutations of real files of every kind a user hands the stack.

Fuzz: seeded byte-level mutations of real files of every kind a user hands the stack (bags,
model files, thermal models, Hall calibrations, tables, calibration points). Each read ends in the
data or in the reader's own error naming the file, never a traceback; a bag that still reads holds
exactly what was written (a changed byte in it is refused, not read as other numbers), and what
``recover_bag`` salvages from it is messages that were written.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from tentacle_bag import (BagError, BagWriter, TableError, import_table, read_bag, recover_bag,
                          rosbags_qos, typestore)
from tentacle_model.hall import DEFAULT_HALL_CALIBRATION, HallCalibration, read_points
from tentacle_model.forc_surface import forc_from_density
from tentacle_model.hysteresis import ModelError, PreisachModel
from tentacle_model.model_files import load_model
from tentacle_model.parameters import ParameterError
from tentacle_model.thermal import DEFAULT_THERMAL_MODEL, ThermalModel, ThermalModelError

MUTATIONS = 120
STRAIN = "tentacle_msgs/msg/Strain"


def mutate(data: bytes, rng: np.random.Generator) -> bytes:
    """Damage data once at random: bits flipped, a cut, bytes inserted or repeated, a BOM."""
    kind = int(rng.integers(7))
    at = int(rng.integers(len(data)))
    if kind == 0:
        out = bytearray(data)
        for _ in range(int(rng.integers(1, 4))):
            out[int(rng.integers(len(out)))] ^= 1 << int(rng.integers(8))
        return bytes(out)
    if kind == 1:
        return data[:at]
    if kind == 2:
        return data[:at] + bytes(rng.integers(0, 256, int(rng.integers(1, 16)),
                                              dtype=np.uint8)) + data[at:]
    if kind == 3:
        end = min(len(data), at + int(rng.integers(1, 64)))
        return data[:end] + data[at:end] + data[end:]
    if kind == 4:
        digit = next((k for k in range(at, len(data)) if chr(data[k]).isdigit()), None)
        return data if digit is None else data[:digit] + b"1e308" + data[digit + 1:]
    if kind == 5:
        return b"\xef\xbb\xbf" + data
    return data[:at] + b"\x00\xff" + data[at:]


def outcome(read, error: type[Exception], path: Path):
    """Return what ``read()`` returns, or None for ``error`` naming ``path``; else fail."""
    try:
        return read()
    except error as problem:
        assert str(path) in str(problem), f"the error does not name the file: {problem}"
        assert "\n" not in str(problem).strip() or error is BagError, problem
        return None


def small_bag(path: Path) -> dict[int, bytes]:
    """Three seconds of /bench/strain at 40 Hz (three chunks); log time -> the bytes written."""
    store = typestore()
    t = store.types
    writer = BagWriter(path, {"/bench/strain": (STRAIN, rosbags_qos(reliable=False, depth=10))})
    written = {}
    for k in range(120):
        ns = 1_700_000_000_000_000_000 + k * 25_000_000
        message = t[STRAIN](header=t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](
            sec=ns // 10**9, nanosec=ns % 10**9), frame_id="bench"), strain=1.0 + 0.001 * k,
            displacement_m=0.0)
        written[ns] = bytes(store.serialize_cdr(message, STRAIN))
        writer.write("/bench/strain", ns, written[ns])
    writer.close()
    return written


def read_payloads(path: Path) -> dict[int, bytes]:
    series = read_bag(path)["/bench/strain"]
    store = typestore()
    return {int(t): bytes(store.serialize_cdr(m, STRAIN)) for t,
            m in zip(series.time_ns, series.messages)}


@pytest.mark.parametrize("part", ["mcap", "metadata.yaml"])
def test_a_damaged_bag_is_refused_or_reads_exactly_what_was_written(tmp_path, part):
    written = small_bag(tmp_path / "bag")
    assert read_payloads(tmp_path / "bag") == written
    original = next((tmp_path / "bag").glob("*.mcap")) if part == "mcap" \
        else tmp_path / "bag" / "metadata.yaml"
    rng = np.random.default_rng(11 if part == "mcap" else 12)
    outcomes = {"read": 0, "refused": 0, "recovered": 0}
    for trial in range(MUTATIONS):
        bag = tmp_path / f"damaged{trial}"
        shutil.copytree(tmp_path / "bag", bag)
        target = bag / original.name
        target.write_bytes(mutate(original.read_bytes(), rng))
        read = outcome(lambda: read_payloads(bag), BagError, bag)
        if read is not None:
            assert read == written, f"mutation {trial}: a damaged bag read as other data"
            outcomes["read"] += 1
        else:
            outcomes["refused"] += 1
        salvaged = outcome(lambda: recover_bag(bag, tmp_path / f"recovered{trial}"), BagError, bag)
        if salvaged is not None:
            kept = read_payloads(tmp_path / f"recovered{trial}")
            assert all(written.get(t) == data for t,
                       data in kept.items()), f"mutation {trial}: recovered a damaged message"
            outcomes["recovered"] += 1
        shutil.rmtree(bag)
    assert outcomes["refused"] > 0 or part == "metadata.yaml", outcomes  # the damage was seen


def model_file(path: Path) -> Path:
    nodes = np.arange(25.0, 64.0 + 1e-9, 3.0)
    forc = forc_from_density(nodes, lambda a,
                             b: 0.004 * np.exp(-((a - 44.0) ** 2 + (b - 36.0) ** 2) / 60.0))
    PreisachModel.from_forc(nodes, nodes, np.stack([forc, 1.2 * forc]), loads_n=[2.0, 3.0],
                            offset=[0.9, 0.85]).save(path)
    return path


def table_file(path: Path) -> Path:
    temperature = np.concatenate([np.linspace(30.0, 140.0, 60), np.linspace(140.0, 30.0, 60)])
    strain = 0.045 / (1.0 + np.exp((temperature - 70.0) / 4.0))
    path.write_text("Temperature Strain\n" + "\n".join(f"{a:.3f} {b:.6f}" for a,
                                                       b in zip(temperature, strain)) + "\n")
    return path


def points_file(path: Path) -> Path:
    rows = [f"{axis},{angle},{1.65 + angle / 60.0:.4f}" for axis in ("x1", "y1", "x2", "y2", "x3",
                                                                     "y3")
            for angle in (-30, -15, 0, 15, 30)]
    path.write_text("axis,angle_deg,volts\n" + "\n".join(rows) + "\n")
    return path


KINDS = {
    "model": (model_file, lambda p: load_model(p), ModelError),
    "thermal model": (lambda p: shutil.copy(DEFAULT_THERMAL_MODEL, p) and p, ThermalModel.load,
                      ThermalModelError),
    "hall calibration": (lambda p: shutil.copy(DEFAULT_HALL_CALIBRATION, p) and p,
                         HallCalibration.load,
                         ParameterError),
    "points": (points_file, read_points, ParameterError),
}


@pytest.mark.parametrize("kind", list(KINDS))
def test_a_damaged_file_is_refused_in_one_line_or_read(tmp_path, kind):
    make, read, error = KINDS[kind]
    original = make(tmp_path / "original")
    assert read(original) is not None
    rng = np.random.default_rng(len(kind))
    refused = 0
    for trial in range(MUTATIONS):
        damaged = tmp_path / f"damaged{trial}"
        damaged.write_bytes(mutate(Path(original).read_bytes(), rng))
        refused += outcome(lambda: read(damaged), error, damaged) is None
    assert refused > 0


def test_a_damaged_table_is_refused_in_one_line_or_imported(tmp_path):
    original = table_file(tmp_path / "loop.txt")
    rng = np.random.default_rng(5)
    for trial in range(MUTATIONS // 2):
        damaged = tmp_path / f"damaged{trial}.txt"
        damaged.write_bytes(mutate(original.read_bytes(), rng))
        outcome(lambda: import_table(damaged, tmp_path / f"bag{trial}", temperature="0",
                                     strain="1", load=2.5,
                                     invert_strain=True),
                TableError, damaged)


def test_a_byte_order_mark_loses_no_row_and_a_binary_points_file_is_one_line(tmp_path):
    table = table_file(tmp_path / "loop.txt")
    table.write_bytes(b"\xef\xbb\xbf" + table.read_bytes())
    info = import_table(table, tmp_path / "bag", temperature="Temperature", strain="Strain",
                        load=2.5,
                        invert_strain=True)
    assert len(read_bag(tmp_path / "bag")["/bench/strain"].messages) == 120, info
    binary = tmp_path / "points.bin"
    binary.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(ParameterError, match="points.bin: not UTF-8 text"):
        read_points(binary)


def test_model_numbers_beyond_any_quantity_and_deep_nesting_are_refused(tmp_path):
    path = model_file(tmp_path / "model.json")
    data = json.loads(path.read_text())
    data["offsets"][0] = 1e308
    path.write_text(json.dumps(data))
    with pytest.raises(ModelError, match=r"\$\.offsets\[0\] = 1e\+308 is beyond"):
        load_model(path)
    path.write_text("[" * 5000 + "]" * 5000)
    with pytest.raises(ModelError, match="nested"):
        load_model(path)
    data = json.loads(model_file(tmp_path / "estimated.json").read_text())
    data["input"] = "estimated"
    data["provenance"]["notes"] = {"input_estimate": "thermal_bench.json"}
    path.write_text(json.dumps(data))
    with pytest.raises(ModelError, match="note 'input_estimate' must be a JSON dict"):
        load_model(path)
