"""The closed loop through the real graph (driver, bench_pid, reference, recorder) and its bag."""

import json
import os

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from tentacle_bag import read_bag
from tentacle_experiments import BenchRun, bench_metrics, run_bench
from tentacle_control.references import parse_reference

pytestmark = pytest.mark.graph

YEAR_2020_S = 1_577_836_800.0


@pytest.fixture(scope="module")
def experiment(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "step-up"
    # 10x leaves CPU headroom on 2 cores: the bag check below counts lost samples.
    run = BenchRun("step-up", parse_reference("step:1.0:1.3", lead_s=15.0, hold_s=15.0),
                   rate_factor=10.0)
    metrics = run_bench(run, out, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    return out, run, metrics


def test_pid_tracks_the_step_through_dds(experiment):
    out, run, metrics = experiment
    assert metrics["settling_time_s"][0] is not None and metrics["settling_time_s"][0] < 6.0
    assert metrics["overheat_events"] == 0
    # The hottest wire by what saw it. The thermocouple lags the wire but also reads the PWM's
    # pickup on top of it (App. D), so either peak may be the higher: they agree within a few K.
    assert abs(metrics["peak_wire_true_c"] - metrics["peak_temperature_c"]) <= 5.0
    assert metrics["peak_wire_estimated_c"] is not None and set(metrics["peak_sources"]) \
        >= {"peak_wire_true_c"}
    assert not out.with_name(out.name + ".partial").exists()
    assert (out / "step-up.png").stat().st_size > 10_000


def test_bag_is_rosbag2_mcap_with_statistics_and_40_hz_strain(experiment):
    out, run, metrics = experiment
    bag = out / "bag"
    assert (bag / "metadata.yaml").is_file()
    mcap_files = list(bag.glob("*.mcap"))
    assert [f.name
            for f in mcap_files] == ["bag.mcap"]  # a finished bag's file is not named *.partial
    assert "partial" not in (bag / "metadata.yaml").read_text()
    with mcap_files[0].open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and summary.statistics is not None \
        and summary.statistics.message_count > 0
    # Real times: nothing logged at 0 before the first /clock (a bag starting in 1970 that "lasts"
    # 57 years), and the bag spans the run, from the graph's start to its stop.
    with AnyReader([bag]) as reader:
        start_s, end_s = reader.start_time / 1e9, reader.end_time / 1e9
    assert start_s > YEAR_2020_S, start_s
    assert run.reference.duration_s <= end_s - start_s, (start_s, end_s)
    # within 1 % of the run's span
    assert metrics["bag_timeline"]["problem"] is None, metrics["bag_timeline"]
    series = read_bag(bag)
    for topic in ("/bench/strain", "/bench/temperature", "/bench/strain_reference", "/duty_cycle"):
        assert topic in series and len(series[topic].messages) > 10, topic
    stamps = series["/bench/strain"].stamp_s
    steps = np.diff(stamps)
    assert np.median(steps) == pytest.approx(0.025, abs=1e-6)
    # Over the experiment (from the first reference on, when the graph is connected).
    t0 = series["/bench/strain_reference"].log_time_s[0]
    window = stamps[(stamps >= t0) & (stamps <= t0 + run.reference.duration_s)]
    expected = run.reference.duration_s * 40.0
    gaps = [(round(float(a - t0), 2), round(float(b - a), 3)) for a,
            b in zip(window[:-1], window[1:])
            if b - a > 0.03]
    assert len(window) >= 0.97 * expected, (
        f"{len(window)} of {expected:.0f} samples recorded; first {window[0] - t0:.3f} s after "
        f"the first reference; gaps (s after the first reference, length): {gaps[:10]}")


def test_metrics_recomputed_from_the_bag_agree_with_metrics_json(experiment):
    out, run, _ = experiment
    stored = json.loads((out / "metrics.json").read_text())
    stored.pop("bag_timeline")  # the bag's start and span, checked in the test above
    assert stored.pop("cooling_bound_s") == [None]  # an upward step has no cooling bound
    # but a heating one (full duty), which PID at 50 % cannot beat
    heating = stored.pop("heating_bound_s")
    assert heating[0] is not None and 0.0 < heating[0] < stored["settling_time_s"][0]
    # the generator's logged start, which the bag does not hold
    start_s = stored.pop("reference_start_s")
    stored.pop("reference_heard_after_s")
    assert bench_metrics(out / "bag", run.reference.duration_s, lead_s=run.reference.lead_s,
                         start_s=start_s) == stored


def test_corrupt_bag_is_refused_with_its_path(tmp_path):
    from tentacle_bag import BagError
    bad = tmp_path / "broken.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n garbage")
    with pytest.raises(BagError, match="broken.mcap"):
        read_bag(bad)


def test_a_bare_mcap_reads_like_its_bag_directory(experiment):
    out, _, _ = experiment
    bare = next((out / "bag").glob("*.mcap"))
    assert len(read_bag(bare)["/bench/strain"].messages) \
        == len(read_bag(out / "bag")["/bench/strain"].messages)


def test_gain_scheduled_pid_through_the_graph(tmp_path):
    model = synthetic_model(tmp_path / "model.json")
    run = BenchRun("gs", parse_reference("steps:1.0:1.2:0.1", lead_s=15.0, hold_s=12.0),
                   controller="gs",
                   rate_factor=10.0, model_file=model)
    metrics = run_bench(run, tmp_path / "gs", domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    assert all(s is not None and s < 8.0 for s in metrics["settling_time_s"])
    assert metrics["cooling_bound_s"] == [None,
                                          None] and all(b is not None
                                                        for b in metrics["heating_bound_s"])


def synthetic_model(path):
    """Return a smooth single-surface model of the virtual bench's band (enough to steer by)."""
    import numpy as np
    from tentacle_model.forc_surface import forc_from_density
    from tentacle_model.hysteresis import PreisachModel
    nodes = np.arange(25.0, 64.0 + 1e-9, 3.0)
    forc = forc_from_density(nodes, lambda a,
                             b: 0.0045 * np.exp(-((a - 44.0) ** 2 + (b - 34.0) ** 2) / 60.0))
    PreisachModel.from_forc(nodes, nodes, forc, loads_n=[2.5], offset=0.9).save(path)
    return path


def test_feedforward_feedback_cascade_through_the_graph(tmp_path):
    """
    The feedforward-feedback cascade through the graph.

    bench_ffb with preisach_server: the feedforward is in use, the loop settles, nothing
    overheats.
    """
    import numpy as np
    model = synthetic_model(tmp_path / "model.json")
    run = BenchRun("ffb", parse_reference("steps:1.0:1.3:0.15", lead_s=15.0, hold_s=15.0),
                   controller="ffb",
                   rate_factor=10.0, model_file=model)
    metrics = run_bench(run, tmp_path / "ffb", domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    assert all(s is not None and s < 12.0
               for s in metrics["settling_time_s"]), metrics["settling_time_s"]
    assert metrics["overheat_events"] == 0 and metrics["compute_time_us_median"] > 0.0
    status = read_bag(tmp_path / "ffb" / "bag",
                      ["/bench/controller_status"])["/bench/controller_status"]
    feedforward = np.array([m.feedforward_c for m in status.messages])
    assert {m.controller for m in status.messages} == {"ffb"}
    assert np.isfinite(feedforward).mean() > 0.9  # the model answered nearly all the time
    estimate = np.array([m.temperature_estimate_c for m in status.messages])
    assert np.isfinite(estimate).all() and 15.0 < estimate.min() and estimate.max() < 70.0


def test_ffb_without_its_model_service_falls_back_to_feedback_and_says_so(tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from graph_helpers import Probe, start_graph

    from tentacle_bringup import share_config
    from tentacle_bringup import NodeSpec

    params = share_config("bench_ffb.yaml")
    graph = start_graph(
        tmp_path,
        NodeSpec("tentacle_control", "bench_ffb", "bench_ffb", [params], {}),
        NodeSpec("tentacle_control", "reference_generator", "reference_generator", [params],
                 {"reference": "step:1.0:1.2", "lead_s": 1.0, "hold_s": 60.0}),
        NodeSpec("tentacle_driver", "mock_driver", "mock_driver", [params],
                 {"wait_for_subscribers": 1}))
    probe = Probe("ffb_probe")
    warnings, strains = [], []
    probe.node.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda m: warnings.extend(s.message for s in m.status
                                  if s.name == "bench_ffb: cascade" and s.level
                                  == DiagnosticStatus.WARN), 10)
    from tentacle_ros.node_support import SENSOR_QOS
    from tentacle_msgs.msg import Strain
    probe.node.create_subscription(Strain, "/bench/strain", lambda m: strains.append(m.strain),
                                   SENSOR_QOS)
    try:
        assert probe.spin_until(lambda: any("feedback only" in w for w in warnings),
                                20.0), warnings
        probe.spin_until(lambda: len(strains) > 40 * 12,
                         30.0)  # 12 s of real time under the fallback PID
        graph.check()
    finally:
        probe.close()
        graph.stop()
    assert "not available" in " ".join(warnings)
    assert max(strains) > 1.05  # the fallback PID heats toward the reference instead of hanging


def test_the_in_process_loop_gives_the_graphs_metrics(experiment, tmp_path):
    """
    The in-process loop gives the graph's metrics.

    The same run without DDS (bench_inprocess): same parameters, plant and sample order, so the
    same step response; it leaves the same bag, metrics.json and plot.
    """
    from tentacle_experiments import run_bench_inprocess

    out, run, graph = experiment
    local = run_bench_inprocess(run, tmp_path / "in-process")
    assert local["settling_time_s"][0] == pytest.approx(graph["settling_time_s"][0], abs=0.2)
    assert local["overshoot_pct"][0] == pytest.approx(graph["overshoot_pct"][0], abs=1.0)
    # Both scored from the reference's start (the generator's logged one in the graph, not when the
    # recorder first heard it, seconds later at worst). The graph's controller can hear it late
    # too and start its warm-up late, which the whole-run score counts; after the lead it cannot.
    assert local["rmse"] == pytest.approx(graph["rmse"], rel=0.15)
    assert local["rmse_after_lead"] == pytest.approx(graph["rmse_after_lead"], rel=0.05)
    assert graph["reference_heard_after_s"] >= 0.0
    assert local["peak_temperature_c"] == pytest.approx(graph["peak_temperature_c"], abs=1.0)
    # In process the reference starts with the first sample; in the graph the reference generator
    # starts when it hears /clock, never early, and late by discovery (at 10x a tenth of a second
    # of wall time is a second of the run): up to two seconds (80 samples) of its end go
    # unrecorded.
    assert local["bag_timeline"]["problem"] is None
    assert local["strain_samples"] == round(run.reference.duration_s * 40.0) + 1
    assert local["strain_samples"] - 80 <= graph["strain_samples"] <= local["strain_samples"]
    metrics = json.loads((tmp_path / "in-process" / "metrics.json").read_text())
    assert metrics["in_process"]["model_service"] is None
    assert (tmp_path / "in-process" / "step-up.png").stat().st_size > 10_000
