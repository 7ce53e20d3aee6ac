"""
A load profile in process, through the firmware's torque frame.

A load profile in process: the ODrive's torque reaches the plant through the firmware's torque
frame, as the mock driver forwards /bench/load_torque, and the run reports each step's peak error
and recovery as the graph run does.
"""

import json

from tentacle_experiments import BenchRun
from tentacle_experiments import run_bench_inprocess
from tentacle_control.references import parse_reference


def hold(load_profile):
    return BenchRun("hold", parse_reference("levels:1.25:1.25:1.25", lead_s=20.0, hold_s=20.0),
                    load_profile=load_profile)


def test_a_load_step_in_process_disturbs_the_hold_and_is_recovered(tmp_path):
    stepped = run_bench_inprocess(hold("levels:2.5:3.0:2.5"), tmp_path / "stepped")
    steady = run_bench_inprocess(hold(None), tmp_path / "steady")
    events = stepped["disturbance"]
    assert [(e["load_from_n"], e["load_to_n"],
             e["time_s"]) for e in events] == [(2.5, 3.0, 20.0), (3.0, 2.5, 40.0)]
    # The extra half newton stretches the spring: an error the steady hold never shows, then
    # recovered.
    assert all(e["peak_error"] > 2.0 * steady["max_abs_error_after_lead"]
               for e in events), (events, steady)
    assert all(e["recovery_s"] is not None and e["recovery_s"] < 10.0 for e in events), events
    assert "disturbance" not in steady
    assert json.loads((tmp_path / "stepped" / "metrics.json").read_text())["disturbance"] == events
