"""
``./tentacle metrics BAG``: a run's metrics from its bag alone, as its runner scored it.

The runners know their reference; the command reads it from the bag (bench) or takes it as a
launch file names it (tentacle), and must come to the runner's own figures.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tentacle_bag import BagWriter, rosbags_qos
from tentacle_control.references import parse_reference
from tentacle_control.tentacle_references import AXES, parse_tentacle_reference
from tentacle_experiments import BenchRun, TentacleRun, record_tentacle_in_process
from tentacle_experiments import run_bench_inprocess


def metrics_command(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tentacle_experiments", "metrics", *args],
                          capture_output=True, text=True, timeout=300)


def test_a_bench_bag_scores_as_its_runner_scored_it(tmp_path):
    run = BenchRun(name="down", reference=parse_reference("step:1.5:1.0", lead_s=20.0,
                                                          hold_s=20.0))
    runner = run_bench_inprocess(run, tmp_path / "down")
    result = metrics_command(str(tmp_path / "down" / "bag"))
    assert result.returncode == 0, result.stderr
    out = tmp_path / "down" / "bag_metrics"
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "plot.png"]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["lead_s"] == pytest.approx(20.0, abs=0.05)  # read from the bag
    assert metrics["rmse_after_lead"] == pytest.approx(runner["rmse_after_lead"], rel=0.01)
    assert metrics["settling_time_s"][-1] == pytest.approx(runner["settling_time_s"][-1],
                                                           abs=0.05)
    assert metrics["overheat_events"] == runner["overheat_events"]
    assert metrics["finished"] is True and runner["finished"] is True  # /experiment/info said so
    # Once written, kept: a second call is refused until --force.
    again = metrics_command(str(tmp_path / "down" / "bag"))
    assert again.returncode == 2 and "metrics.json" in again.stderr, again.stderr
    assert metrics_command(str(tmp_path / "down" / "bag"), "--force").returncode == 0


def test_a_tentacle_bag_scores_under_the_reference_its_launch_named(tmp_path):
    reference = parse_tentacle_reference("incremental:x:-10:10:10", lead_s=4.0, hold_s=3.0)
    runner = record_tentacle_in_process(TentacleRun("short", reference, "pid"), tmp_path / "run")
    result = metrics_command(str(tmp_path / "run" / "bag"), "--reference",
                             "incremental:x:-10:10:10", "--lead", "4", "--hold", "3",
                             "--out", str(tmp_path / "scored"))
    assert result.returncode == 0, result.stderr
    metrics = json.loads((tmp_path / "scored" / "metrics.json").read_text())
    for axis in AXES:
        assert metrics["axes"][axis]["rmse_deg"] == pytest.approx(runner["axes"][axis]["rmse_deg"],
                                                                  rel=1e-6)
    assert metrics["finished"] is True and runner["finished"] is True
    assert (tmp_path / "scored" / "plot.png").exists() and (tmp_path / "scored" /
                                                            "tip.png").exists()


def test_a_bag_of_neither_robot_is_refused_naming_what_it_holds(tmp_path):
    bag = tmp_path / "other"
    qos = rosbags_qos(reliable=True, depth=10)
    writer = BagWriter(bag, {"/chatter": ("std_msgs/msg/String", qos)})
    writer.close()
    result = metrics_command(str(bag))
    assert result.returncode == 2
    assert "neither a bench bag" in result.stderr and "/chatter" in result.stderr, result.stderr
    missing = metrics_command(str(tmp_path / "nowhere"))
    assert missing.returncode == 2 and "no such bag" in missing.stderr, missing.stderr
