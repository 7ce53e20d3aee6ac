"""The chapter-3 demo's report.md, summary.json and overlay plots, from given run results."""

import json

from tentacle_experiments import EXPERIMENTS, write_report


def metrics(rmse, settling=(), cooling=(), heating=(), after=None):
    return {"rmse": rmse, "rmse_after_lead": rmse if after is None else after,
            "max_abs_error": 0.1,
            "max_abs_error_after_lead": 0.05, "settling_time_s": list(settling),
            "overshoot_pct": [1.0] * len(settling),
            "duration_s": 100.0, "peak_temperature_c": 48.0, "overheat_events": 0,
            "steady_state_error": [0.001] * len(settling), "cooling_bound_s": list(cooling),
            "heating_bound_s": list(heating), "compute_time_us_median": 12.0, "cap_events": 0}


def run(name, controller, m):
    spec = next(e.spec for e in EXPERIMENTS if e.name == name)
    return {"name": name, "dir": f"{name}/{controller}", "controller": controller,
            "reference": spec,
            "load_n": 2.5, "load_profile": None, "wall_s": 10.0, "metrics": m}


def test_report_checks_the_bars_with_their_numbers(tmp_path):
    results = [
        run("sine-120", "pid", metrics(0.03, after=0.0080)),
        run("sine-120", "gs", metrics(0.02, after=0.0040)),
        run("sine-120", "ffb", metrics(0.02, after=0.0064)),
        run("incremental", "gs", metrics(0.01, settling=[0.5, 0.3, 0.4], heating=[0.4, 0.1, 0.1])),
        run("step-down", "pid", metrics(0.2, settling=[36.0], cooling=[30.0])),
    ]
    path = write_report(tmp_path, results, None, list(EXPERIMENTS), ["pid", "gs", "ffb"], 12.0)
    text = path.read_text()
    assert "gs RMSE 0.0040 / PID 0.0080 = **0.50x** (bar <= 0.7x: met" in text
    assert "ffb RMSE 0.0064 / PID 0.0080 = **0.80x** (bar <= 0.7x: missed" in text
    assert "gs settling spread 1.67x" in text and "bar <= 2x: met" in text
    assert "36.0 s = **1.200x** the cooling bound 30.0 s (bar <= 1.15x: missed)" in text
    assert "overheat events over all 5 runs: **0**" in text
    summary = json.loads((tmp_path / "summary.json").read_text())
    entry = summary["experiments"][0]
    assert {"name", "dir", "controller", "reference", "load_n", "metrics"} <= set(entry)
    assert entry["reference"] == "sine:1.25:0.25:120" and entry["dir"] == "sine-120/pid"


def test_a_graph_check_is_reported_beside_its_in_process_twin(tmp_path):
    """
    A graph check is reported beside its in-process twin.

    The quick demo's run made both ways: both rows, the graph's loop latency, the graph named
    among what went through it, and summary.json keeps the pair.
    """
    events = [{"time_s": 20.0, "peak_error": 0.03, "recovery_s": 0.25, "load_from_n": 2.5,
               "load_to_n": 3.0}]
    twin = {**run("disturbance", "ffb", {**metrics(0.03, after=0.0035), "disturbance": events}),
            "path": "in-process"}
    graph = {**run("disturbance", "ffb", {**metrics(0.03, after=0.0034), "disturbance": events,
                                          "loop_latency": {"p50_ms": 1.2, "p99_ms": 3.6,
                                                           "samples": 5000}}),
             "path": "graph", "dir": "disturbance/ffb-graph"}
    text = write_report(tmp_path, [twin], None, list(EXPERIMENTS), ["ffb"], 12.0,
                        checks=[{"graph": graph, "in_process": twin}]).read_text()
    graph_row = ("| disturbance ffb | graph | 0.0034 | 0.25 | 48.0 | 1.20 / 3.60 | "
                 "`disturbance/ffb-graph` |")
    assert graph_row in text
    twin_row = "| disturbance ffb | in-process | 0.0035 | 0.25 | 48.0 | – | `disturbance/ffb` |"
    assert twin_row in text
    assert "preisach_server for ffb): disturbance ffb (beside its in-process twin, below)." in text
    checks = json.loads((tmp_path / "summary.json").read_text())["graph_checks"]
    assert [c["graph"]["dir"] for c in checks] == ["disturbance/ffb-graph"]


def test_the_estimated_input_model_is_reported_beside_the_thermocouple_model(tmp_path):
    """
    The estimated-input model is reported beside the thermocouple model.

    gs with the estimated-input model: its row beside the same run with model.json, the ratio
    of their RMSEs, the model's held-out scores, and summary.json keeps both.
    """
    twin = {**run("step-up", "gs", metrics(0.05, settling=[2.0], after=0.0600)),
            "path": "in-process"}
    with_estimate = {**run("step-up", "gs", metrics(0.05, settling=[1.8], after=0.0540)),
                     "path": "in-process",
                     "dir": "step-up/gs-estimated"}
    held_out = {"load_n": 2.5,
                "trajectories": {"major": {"rmse_pct": 1.7}, "fast_heating": {"rmse_pct": 2.9}}}
    estimated = {"model": {"file": "model_estimated.json", "held_out": held_out},
                 "runs": [with_estimate]}
    text = write_report(tmp_path, [twin], None, list(EXPERIMENTS), ["gs"], 12.0,
                        estimated=estimated).read_text()
    assert "## The estimated-input model" in text
    assert "`model_estimated.json`" in text and "major 1.70 %, fast heating 2.90 %" in text
    assert "| gs | step-up | thermocouple | in-process | 0.0600 |  | 2.00 | 1.0 | 48.0 | 0 |" \
        in text
    assert "| gs | step-up | estimated | in-process | 0.0540 | 0.900x | 1.80 | 1.0 | 48.0 | 0 |" \
        in text
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["estimated_input"]["runs"][0]["dir"] == "step-up/gs-estimated"
    assert "## The estimated-input model" not in write_report(tmp_path, [twin], None,
                                                              list(EXPERIMENTS), ["gs"],
                                                              12.0).read_text()


def test_the_overlay_plot_draws_each_controller_with_its_error(tmp_path):
    import numpy as np

    from tentacle_experiments import overlay_plot

    experiment = next(e for e in EXPERIMENTS if e.name == "step-up")
    t = np.arange(0.0, 60.0, 0.025)
    reference_t = np.array([0.0, 20.0])
    series = {}
    for controller, lag_s in (("pid", 3.0), ("gs", 1.5)):
        strain = 1.0 + 0.5 * np.clip((t - 20.0) / lag_s, 0.0, 1.0)
        series[(experiment.name, controller)] = {
            "reference_t": reference_t, "reference": np.array([1.0, 1.5]), "strain_t": t,
            "strain": strain,
            "temperature_t": t, "temperature": 30.0 + 20.0 * (strain - 1.0)}
    name = overlay_plot(tmp_path, experiment, ["pid", "gs"], series)
    assert name is not None and (tmp_path / name).stat().st_size > 20_000


def test_the_quick_demo_runs_what_the_graph_does_not_run_in_process_and_says_which(tmp_path):
    """
    The quick demo runs in process what the graph does not run, and says which.

    run_demo: a run outside QUICK_GRAPH_RUNS runs in process only (its bag, metrics.json and
    plot as a graph run leaves them), and the result and the report name the path each run took.
    """
    from tentacle_experiments import bench_metrics
    from tentacle_experiments import Experiment, run_demo

    short = Experiment("step-up", "step:1.0:1.2", 5.0, 5.0, title="short step")
    run_demo(tmp_path, controllers=["pid"], experiments=[short], model_file=None, rate_factor=30.0,
             params_file=None, ambient_c=None, lockstep_wait_s=0.05)
    results = json.loads((tmp_path / "summary.json").read_text())["experiments"]
    (result,) = results
    assert result["path"] == "in-process" and result["dir"] == "step-up/pid"
    run_dir = tmp_path / "step-up" / "pid"
    assert json.loads((run_dir / "metrics.json").read_text())["rmse"] == result["metrics"]["rmse"]
    again = bench_metrics(run_dir / "bag", 10.0, lead_s=5.0)
    assert again["rmse"] == result["metrics"]["rmse"]
    report = write_report(tmp_path, results, None, [short], ["pid"], 1.0).read_text()
    assert "In process (`bench_inprocess`" in report \
        and "step-up" in report.split("In process")[1].split(".")[0]
    assert "Through the node graph" in report and "ffb): none." in report
