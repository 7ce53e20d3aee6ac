"""
Self-sensing end to end: bags with the resistance, a model from them, feedback through DDS.

The identification programs play in process with the driver's self_sensing on (short holds, so
that the fixture takes seconds); ``./tentacle identify-self-sensing`` fits two loads and
``evaluate-self-sensing`` scores a third, held out, against the encoder. Then bench_pid runs
through the graph on the mock driver with its feedback from self_sensing_estimator: the strain it
closed on is the estimator's (its status says so), and the encoder scores the run.
"""

import json
import os

import numpy as np
import pytest

from tentacle_bag import read_bag
from tentacle_control.references import parse_reference
from tentacle_driver.protocol import SenseSettings
from tentacle_experiments import BenchRun, main, run_bench, run_experiment
from tentacle_model.bench import load_bench_params

HOLD_SCALE = 0.3
SENSE = SenseSettings(True, 0.5)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    root = tmp_path_factory.mktemp("self_sensing")
    for load in (2.0, 3.0):
        run_experiment("excitation", load_bench_params(load_n=load), root / f"excitation_{load}",
                       hold_scale=HOLD_SCALE, sense=SENSE)
    run_experiment("thermal-pulses", load_bench_params(load_n=2.5), root / "held_out",
                   hold_scale=HOLD_SCALE, sense=SENSE)
    model = root / "self_sensing.json"
    assert main(["identify-self-sensing", str(root / "excitation_2.0"),
                 str(root / "excitation_3.0"), "--out", str(model)]) == 0
    return root, model


def test_the_model_from_two_loads_holds_out_at_a_third(campaign, capsys):
    root, model = campaign
    capsys.readouterr()
    assert main(["evaluate-self-sensing", str(model), str(root / "held_out"), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)["bags"][str(root / "held_out")]
    assert result["load_n"] == 2.5
    assert result["rmse_pct"] < 3.0, result  # the bar, on a held-out history
    assert main(["identify-self-sensing", str(root / "excitation_2.0"), "--out",
                 str(model)]) == 2  # never overwritten without --force


def test_a_bag_without_the_resistance_is_refused_with_its_name(tmp_path, capsys):
    bag = tmp_path / "no_sensing"
    run_experiment("thermal-pulses", load_bench_params(), bag, hold_scale=0.1)
    capsys.readouterr()
    assert main(["identify-self-sensing", str(bag), "--out", str(tmp_path / "m.json")]) == 2
    error = capsys.readouterr().err
    assert str(bag) in error and "self_sensing" in error
    assert not (tmp_path / "m.json").exists()


@pytest.mark.graph
def test_bench_pid_closes_on_the_self_sensed_strain_through_dds(campaign, tmp_path):
    _, model = campaign
    run = BenchRun("sine", parse_reference("sine:1.25:0.25:60", lead_s=10.0, hold_s=50.0),
                   rate_factor=10.0, self_sensing_model=model)
    metrics = run_bench(run, tmp_path / "sine", domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    assert metrics["overheat_events"] == 0
    series = read_bag(tmp_path / "sine" / "bag")
    sensed, encoder = series["/bench/strain_self_sensed"], series["/bench/strain"]
    status = series["/bench/controller_status"]
    assert len(series["/bench/resistance"].messages) > 0.5 * len(encoder.messages)
    # The controller's strain is the estimator's at the same sample, not the encoder's.
    index = np.searchsorted(sensed.time_ns, status.time_ns)
    found = (index < sensed.time_ns.size) & (sensed.time_ns[np.minimum(
        index, sensed.time_ns.size - 1)] == status.time_ns)
    assert found.mean() > 0.95
    np.testing.assert_array_equal(status.values("strain")[found],
                                  sensed.values("strain")[index[found]])
    encoder_at = np.interp(status.time_s[found], encoder.time_s, encoder.values("strain"))
    assert np.abs(status.values("strain")[found] - encoder_at).max() > 1e-4
    # The encoder scores it: the reference is tracked within the stroke.
    assert metrics["rmse"] < 0.06
