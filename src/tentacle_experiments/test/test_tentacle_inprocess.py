"""The tentacle's closed loop in one process: the six axis loops as the nodes build them."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from tentacle_bringup import share_config
from tentacle_bringup import TENTACLE_CONFIG, axis_parameters
from tentacle_experiments import LEAD_S
from tentacle_experiments import LateCommands, run_tentacle_in_process
from tentacle_control.metrics import tentacle_metrics
from tentacle_control.tentacle_references import AXES, parse_tentacle_reference


def test_the_recommended_loops_hold_a_cone_in_process_with_the_graphs_series_and_metrics():
    config = yaml.safe_load(share_config(TENTACLE_CONFIG).read_text())
    # The experiments' lead: recommended's gentle start (start_warm_s) ends inside it.
    reference = parse_tentacle_reference("conical:15:60", lead_s=LEAD_S, hold_s=30.0)
    series = run_tentacle_in_process(reference, axis_parameters(config, "recommended", "x1"))
    assert series["angles"].shape == (len(series["t"]),
                                      len(AXES)) and series["wire_c"].shape[1] == 12
    # Each axis steps at 40 Hz on the 100 Hz samples.
    steps = len(series["status"]["x1"]["t"])
    assert abs(steps - 40 * reference.duration_s) <= 2
    metrics = tentacle_metrics(series, reference)
    for axis in ("x1", "y1", "x2", "y2"):
        assert metrics["axes"][axis]["rmse_deg"] < 3.0, (axis, metrics["axes"][axis])
    assert metrics["overheat_events"] == 0 and metrics["mosfet_limit_events"] == 0
    assert all(metrics["axes"][axis]["start_swings"] == 0 for axis in AXES)  # the start is gentle
    assert np.all(np.isfinite(series["angles"]))


def test_late_commands_land_late_and_in_each_axis_order():
    config = yaml.safe_load(share_config(TENTACLE_CONFIG).read_text())
    section = axis_parameters(config, "pid", "x1")
    reference = parse_tentacle_reference("conical:20:60", lead_s=3.0, hold_s=3.0)
    on_time = run_tentacle_in_process(reference, section)
    none_late = run_tentacle_in_process(reference, section, late=LateCommands(share=0.0))
    assert np.array_equal(on_time["wire_c"], none_late["wire_c"])
    late = run_tentacle_in_process(reference, section,
                                   late=LateCommands(share=1.0, max_late_s=0.05))
    # Every command late: the heat comes later, so the wires lag the on-time run's while they warm.
    warming = on_time["t"] < 2.0
    assert np.all(late["wire_c"][warming].mean(axis=1) <= on_time["wire_c"][warming].mean(axis=1)
                  + 1e-9)
    assert not np.array_equal(late["wire_c"], on_time["wire_c"])
    with pytest.raises(ValueError, match="share in"):
        LateCommands(share=1.5)


def test_an_in_process_run_leaves_a_bag_that_reads_back_to_the_same_metrics(tmp_path):
    """
    An in-process run's bag reads back to the same metrics.

    record_tentacle_in_process: its bag, read as a graph run's (tentacle_series), scores what
    the series it was written from scores; metrics.json and both plots are left beside it.
    """
    from tentacle_experiments import TentacleRun, tentacle_series
    from tentacle_experiments import record_tentacle_in_process

    config = yaml.safe_load(share_config(TENTACLE_CONFIG).read_text())
    reference = parse_tentacle_reference("incremental:x:-10:10:10", lead_s=4.0, hold_s=3.0)
    direct = tentacle_metrics(run_tentacle_in_process(reference,
                                                      axis_parameters(config, "pid", "x1")),
                              reference)
    out = tmp_path / "run"
    metrics = record_tentacle_in_process(TentacleRun("short", reference, "pid"), out)
    assert sorted(p.name for p in out.iterdir()) == ["bag", "metrics.json", "short.png",
                                                     "short_tip.png"]
    for axis in AXES:
        assert metrics["axes"][axis]["rmse_deg"] == pytest.approx(direct["axes"][axis]["rmse_deg"],
                                                                  rel=1e-6)
        assert metrics["axes"][axis]["settling_time_s"] == direct["axes"][axis]["settling_time_s"]
    assert metrics["controller_nodes"] == len(AXES)  # one sender per axis on /duty_cycle
    assert (metrics["overheat_events"],
            metrics["mosfet_limit_events"]) == (direct["overheat_events"],
                                                direct["mosfet_limit_events"])
    assert metrics["bag_timeline"]["problem"] is None
    assert len(tentacle_series(out / "bag")["t"]) == int(round(reference.duration_s * 100))
