"""Bad input to ./tentacle demo: a clear message, exit 2, nothing that looks complete."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def demo(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "tentacle_experiments", "demo", *args],
                          capture_output=True,
                          text=True, timeout=60, cwd=cwd)


def test_unknown_experiment(tmp_path):
    result = demo("--out", str(tmp_path / "o"), "--experiments", "step-up,backflip")
    assert result.returncode == 2 and "unknown experiment(s) backflip" in result.stderr
    assert not (tmp_path / "o" / "summary.json").exists()


def test_missing_and_invalid_parameter_file(tmp_path):
    result = demo("--out", str(tmp_path / "o"), "--params", str(tmp_path / "nope.yaml"))
    assert result.returncode == 2 and "nope.yaml: parameter file not found" in result.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text("version: 2\nenvironment: {ambient_c: 500}\n")
    result = demo("--out", str(tmp_path / "o"), "--params", str(bad))
    assert result.returncode == 2 and "ambient_c: 500.0 is above its maximum" in result.stderr


@pytest.mark.skipif(os.geteuid() == 0,
                    reason="root can write anywhere; covered by the file case below")
def test_non_writable_out_directory(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    result = demo("--out", str(locked / "o"))
    assert result.returncode == 2 and "not writable" in result.stderr


def test_out_that_is_a_file(tmp_path):
    target = tmp_path / "file"
    target.write_text("x")
    result = demo("--out", str(target))
    assert result.returncode == 2 and "not writable" in result.stderr


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "tentacle_experiments", *args],
                          capture_output=True, text=True,
                          timeout=120)


def test_bench_experiment_bad_input(tmp_path):
    result = run_cli("experiment", "bench", "--controller", "bangbang", "--out",
                     str(tmp_path / "x"))
    assert result.returncode == 2 and "unknown controller 'bangbang'" in result.stderr
    result = run_cli("experiment", "bench", "--controller", "gs", "--model",
                     str(tmp_path / "none.json"),
                     "--out", str(tmp_path / "x"))
    assert result.returncode == 2 and "model file not found" in result.stderr
    result = run_cli("experiment", "bench", "--reference", "ramp:1:2", "--out",
                     str(tmp_path / "x"))
    assert result.returncode == 2 and "unknown kind 'ramp'" in result.stderr
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("executable, override, message", [
    ("bench_ffb", "falling_lead_excess_k:=6",
     "expecting type 'DOUBLE'"),  # an integer where a float belongs
    ("bench_ffb", "falling_lead_excess_k:=600.0", "out of range"),
    ("bench_ffb", "temperature_source:=thermistor",
     "temperature_source 'thermistor'"),  # the node's own check
    ("bench_controller", "law:=bangbang", "law 'bangbang' is not one of pid, gs, ffb"),
    ("bench_controller", "law:=gs",
     "parameter 'model_file' is required"),  # the law's own parameters
])
def test_a_node_refuses_a_bad_parameter_in_one_line(executable, override, message):
    node = ROOT / "install" / "tentacle_control" / "lib" / "tentacle_control" / executable
    result = subprocess.run([str(node), "--ros-args", "-p", override], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 2 and message in result.stderr, result.stderr
    assert result.stderr.startswith(f"[{executable}] error:") and "Traceback" not in result.stderr


@pytest.mark.parametrize("args, option", [
    (("experiment", "bench", "--rate-factor", "0"), "--rate-factor"),
    (("experiment", "bench", "--rate-factor", "-3"), "--rate-factor"),
    (("experiment", "bench", "--rate-factor", "NaN"), "--rate-factor"),
    (("experiment", "bench", "--duration", "0"), "--duration"),
    (("experiment", "bench", "--duration", "1e12"), "--duration"),
    (("experiment", "forc", "--load", "inf"), "--load"),
    (("calibrate-hall", "--virtual", "-4"), "--virtual"),
    (("calibrate-hall", "--virtual", "2.5"), "--virtual"),
    (("identify", "bag", "--grid-step", "nan"), "--grid-step"),
])
def test_a_numeric_option_out_of_range_is_refused_before_anything_runs(tmp_path, args, option):
    out = tmp_path / "x"
    result = run_cli(*args, "--out", str(out))
    assert result.returncode == 2, result.stderr
    assert option in result.stderr and "Traceback" not in result.stderr, result.stderr
    assert not out.exists() and not out.with_name("x.partial").exists()


@pytest.mark.parametrize("command",
                         [("identify", "no_such_bag"), ("identify-thermal", "no_such_bag"),
                          ("calibrate-hall", "--virtual", "5")])
def test_an_output_file_is_never_replaced_silently_nor_a_folder_taken_for_one(tmp_path, command):
    """
    An output file is never replaced silently, nor a folder taken for one.

    identify, identify-thermal and calibrate-hall check --out before any work: an existing file
    needs --force, a folder is a one-line error; the old file is untouched either way.
    """
    existing = tmp_path / "out.json"
    existing.write_text('{"kept": true}\n')
    result = run_cli(*command, "--out", str(existing))
    assert result.returncode == 2 \
        and "already exists; pass --force" in result.stderr, result.stderr
    result = run_cli(*command, "--out", str(tmp_path))
    assert result.returncode == 2 \
        and "is a folder; --out names the file" in result.stderr, result.stderr
    assert "Traceback" not in result.stderr and existing.read_text() == '{"kept": true}\n'


def test_calibrate_hall_with_force_replaces_the_file_whole(tmp_path):
    existing = tmp_path / "hall.json"
    existing.write_text("old\n")
    result = run_cli("calibrate-hall", "--virtual", "7", "--out", str(existing), "--force")
    assert result.returncode == 0, result.stderr
    assert existing.read_text().startswith("{")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hall.json"]


def test_the_identification_grid_reaches_a_high_temperature_alloys_range(tmp_path, capsys):
    """--alpha0 / --beta0 take a grid near 300 degC (NiTiHf); beyond 400 degC is refused."""
    from tentacle_experiments import main

    missing = str(tmp_path / "no_bag")
    common = ["identify", missing, "--out", str(tmp_path / "m.json")]
    assert main(common + ["--beta0", "250", "--alpha0", "330"]) != 0  # no bag there ...
    assert "no_bag" in capsys.readouterr().err  # ... which is all it says
    with pytest.raises(SystemExit) as refused:
        main(common + ["--alpha0", "450"])
    assert refused.value.code == 2 and "--alpha0" in capsys.readouterr().err
