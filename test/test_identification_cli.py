"""Identification end to end: experiment bag -> model file -> held-out evaluation, bad input."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from tentacle_bag import BagWriter, rosbags_qos, run_finished
from tentacle_experiments import identify_thermal
from tentacle_bag import SampleWriter
from tentacle_experiments import run_program
from tentacle_driver.virtual_firmware import bench_firmware, step_bench
from tentacle_model.bench import BenchPlant, load_bench_params
from tentacle_model.model_files import load_model


def cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "tentacle_experiments", *args],
                          capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="module")
def forc_bag(tmp_path_factory):
    bag = tmp_path_factory.mktemp("ident") / "forc_2.5"
    # Six curves per branch (the full campaign's 14 take 2.3x as long; the demo records those).
    result = cli("experiment", "forc", "--load", "2.5", "--curves", "6", "--out", str(bag))
    assert result.returncode == 0, result.stderr
    assert "forc at 2.5 N" in result.stderr
    assert sorted(f.name for f in bag.iterdir()) == ["forc_2.5.mcap",
                                                     "metadata.yaml"]  # named as finished
    # Said before it starts: how long the program runs on a real bench, which is what it ran.
    announced = re.search(r"forc: (\d+):(\d\d)(?::(\d\d))? \(h:mm:ss\)", result.stderr)
    ran = re.search(r"(\d+) s of bench time", result.stderr)
    assert announced and ran, result.stderr
    parts = [int(x) for x in announced.groups() if x is not None]
    seconds = sum(value * 60 ** (len(parts) - 1 - k) for k, value in enumerate(parts))
    assert abs(seconds - int(ran.group(1))) <= 1
    assert run_finished(bag) is True
    return bag


def test_experiment_identify_evaluate(forc_bag, tmp_path):
    model_path = tmp_path / "model.json"
    result = cli("identify", str(forc_bag), "--out", str(model_path))
    assert result.returncode == 0, result.stderr
    model = load_model(model_path)
    assert model.provenance.method == "least-squares"  # the default
    assert model.provenance.bags == [str(forc_bag)] and model.loads_n == [2.5]
    result = cli("evaluate-model", str(model_path), "--json", "--plots", str(tmp_path / "plots"))
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert set(report["trajectories"]) >= {"major", "minor", "random", "fast_heating"}
    # sanity bound; the note has the figures
    assert report["trajectories"]["major"]["rmse_pct"] < 5.0
    assert (tmp_path / "plots" / "major.png").is_file() \
        and (tmp_path / "plots" / "forc_surface.png").is_file()
    dual_path = tmp_path / "dual.json"
    # Six curves put the reversals up to 14 K apart: the FORC surfaces take a grid that coarse.
    result = cli("identify", str(forc_bag), "--method", "dual", "--grid-step", "7", "--out",
                 str(dual_path))
    assert result.returncode == 0, result.stderr
    assert load_model(dual_path).kind == "dual"


def test_bag_missing_a_topic_is_refused(tmp_path):
    bag = tmp_path / "no_temperature"
    writer = BagWriter(bag,
                       {"/bench/strain": ("tentacle_msgs/msg/Strain",
                                          rosbags_qos(reliable=False, depth=5))})
    writer.close()
    result = cli("identify", str(bag), "--load", "2.5", "--out", str(tmp_path / "m.json"))
    assert result.returncode == 2
    assert "missing topic(s) /bench/temperature (has /bench/strain)" in result.stderr
    assert not (tmp_path / "m.json").exists()


def test_other_bad_input(tmp_path, forc_bag):
    assert "no such bag" in cli("identify", str(tmp_path / "nothing"), "--out",
                                str(tmp_path / "m.json")).stderr
    assert "unknown method" in cli("identify", str(forc_bag), "--method", "magic", "--out",
                                   str(tmp_path / "m.json")).stderr
    assert "unknown experiment" in cli("experiment", "juggle", "--out", str(tmp_path / "b")).stderr
    assert "--curves is for the forc experiment" in cli("experiment", "pwm-grid", "--curves", "6",
                                                        "--out",
                                                        str(tmp_path / "b")).stderr
    assert "outside [2, 50]" in cli("experiment", "forc", "--curves", "1", "--out",
                                    str(tmp_path / "b")).stderr
    old = tmp_path / "old.json"
    old.write_text(json.dumps({"format": "tentacle-preisach", "version": 0}))
    result = cli("evaluate-model", str(old))
    assert result.returncode == 2 and "version 0 is not supported" in result.stderr


def test_thermal_model_from_steady_states(tmp_path):
    params = load_bench_params()
    plant = BenchPlant(params)
    recorder = SampleWriter(tmp_path / "grid",
                            {"experiment": "pwm-grid", "load_n": 2.5, "ambient_c": 22.0})
    program = [(0.0, 60.0)] + [(d, 90.0) for d in (0.02, 0.05, 0.08, 0.11, 0.14, 0.03, 0.0)]
    run_program(bench_firmware(plant), program, recorder, "steady")
    recorder.close()
    model = identify_thermal([str(tmp_path / "grid")])
    # E.8 has no natural-convection exponent and the readings drift while PWM is on: ~1.7 degC.
    assert model.points >= 6 and model.rmse_c < 2.5
    assert model.ambient_c == pytest.approx(22.0, abs=0.5)
    # The fitted model reproduces a steady state it was fitted on within a kelvin or two.
    assert np.isfinite(model.a_w_per_k_m) and model.b_w_per_k > 0


def test_the_recorder_writes_what_rosbags_would_and_reads_back(tmp_path):
    """The SampleWriter's CDR templates are rosbags' serialisation byte for byte, and read back."""
    import math

    from tentacle_model.topics import BENCH_TOPICS
    from tentacle_bag import CdrTemplate, read_bag, typestore
    store = typestore()
    strain_type = store.types["tentacle_msgs/msg/Strain"]
    header, stamp = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]

    def build(sec, nanosec, strain, m):
        return strain_type(header=header(stamp=stamp(sec=sec, nanosec=nanosec), frame_id="bench"),
                           strain=strain,
                           displacement_m=m)
    template = CdrTemplate(store, BENCH_TOPICS["/bench/strain"], build,
                           {"sec": "<i", "nanosec": "<I", "strain": "<d", "m": "<d"})
    rng = np.random.default_rng(3)
    for _ in range(200):
        values = dict(sec=int(rng.integers(0, 2**31 - 1)), nanosec=int(rng.integers(0, 10**9)),
                      strain=float(rng.normal()), m=float(rng.normal()) * 1e-3)
        assert template.serialize(**values) \
            == bytes(store.serialize_cdr(build(**values), BENCH_TOPICS["/bench/strain"]))

    params = load_bench_params(None, load_n=2.5)
    # same seed: the same noise, sample for sample
    recorded, twin = BenchPlant(params), BenchPlant(params)
    recorded_firmware, twin_firmware = bench_firmware(recorded), bench_firmware(twin)
    recorder = SampleWriter(tmp_path / "bag", {"experiment": "test", "load_n": 2.5})
    expected = []
    try:
        for duty, seconds in [(0.12, 1.0), (0.0, 1.0)]:
            for _ in range(int(seconds * params.sensors.sample_rate_hz)):
                recorder.sample(recorded, duty, step_bench(recorded_firmware, duty))
                s = step_bench(twin_firmware, duty)
                expected.append((s.time_s, twin.geometry.strain(s.encoder_counts),
                                 s.thermocouple_c, s.battery_v,
                                 s.current_a, s.duty))
    finally:
        recorder.close()
    series = read_bag(tmp_path / "bag",
                      ["/bench/strain", "/bench/temperature", "/bench/power",
                       "/duty_cycle/applied"])
    e = np.array(expected)
    # Plant time 0 is the recorder's start: the bag's timeline is the day it was recorded.
    assert series["/bench/strain"].time_s[0] > 1.5e9
    assert np.allclose(series["/bench/strain"].time_s - recorder.start_ns * 1e-9, e[:, 0],
                       atol=1e-6)
    assert np.array_equal([m.strain for m in series["/bench/strain"].messages], e[:, 1])
    assert np.array_equal([m.temperature for m in series["/bench/temperature"].messages], e[:, 2])
    power = series["/bench/power"].messages
    assert np.allclose([m.voltage for m in power], e[:, 3],
                       rtol=1e-6) and all(math.isnan(m.charge) for m in power)
    assert np.allclose([-m.current for m in power], e[:, 4],
                       atol=1e-6)  # negative: the pack discharges
    assert np.allclose([m.duty[0] for m in series["/duty_cycle/applied"].messages], e[:, 5],
                       atol=1e-7)
    assert {m.header.frame_id for m in series["/bench/strain"].messages} == {"bench"}


def test_the_programs_scale_to_a_spring_that_saturates_elsewhere_and_settles_slower(tmp_path):
    from tentacle_control.identification_schedules import scaled
    from tentacle_experiments import mount_tentacle_spring, run_experiment
    from tentacle_model.bench import load_bench_params
    from tentacle_model.tentacle import load_tentacle_params
    assert scaled([(0.1, 5.0), (0.5, 1.0)], 3.0, 2.0) == [(pytest.approx(0.3), 10.0),
                                                          (1.0, 2.0)]  # at most 1
    bench = mount_tentacle_spring(load_bench_params(load_n=5.0), "")
    assert bench.spring == load_tentacle_params().spring and bench.load.force_n == 5.0
    for bad in ({"saturation_duty": 0.0}, {"hold_scale": -1.0}):
        with pytest.raises(ValueError, match="saturation duty|hold scale"):
            run_experiment("pwm-grid", bench, tmp_path / "grid", **bad)
    assert not (tmp_path / "grid").exists()
