"""
A run's metrics and plots from any bag of its topics, however it was recorded.

The runners (``bench_graph_run``, ``bench_inprocess``, ``tentacle_graph_run``) know their
reference and write metrics.json beside the bag they record. A run started another way, by
``ros2 launch tentacle_bringup bench_pid.launch.py`` or recorded with ``ros2 bag record``, leaves a
bag only; ``./tentacle metrics BAG`` gives it the same metrics.json and plot. The bench's bag holds
the reference each control step used (/bench/controller_status), so its span and lead are read
from the bag; a tentacle bag's statuses hold each axis's reference values but not the steps they
make up, so its reference comes from the command line, by default the one tentacle.launch.py
plays (config/tentacle.yaml). Whether the run played to its end is the bag's /experiment/info's
``finished``, which the reference generator sets when its reference is over.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

from tentacle_bag import (BagError, bag_topics, experiment_info, read_bag, run_finished,
                          timeline_check)
from tentacle_bringup import TENTACLE_CONFIG, share_config
from tentacle_control.metrics import tentacle_metrics
from tentacle_control.tentacle_references import TentacleReference, parse_tentacle_reference
from tentacle_model import topics
from tentacle_model.outputs import check_output, write_text
from tentacle_model.tentacle import load_tentacle_params

from .bench_results import bench_metrics, bench_series, plot_bench
from .tentacle_results import plot_tentacle, plot_tip, tentacle_series


def bag_robot(bag: Path) -> str:
    """Return 'bench' or 'tentacle' by the topics ``bag`` holds; BagError for neither."""
    held = bag_topics(bag)
    if topics.BENCH_STRAIN in held:
        return "bench"
    if topics.JOINT_STATES in held:
        return "tentacle"
    raise BagError(f"{bag}: neither a bench bag ({topics.BENCH_STRAIN}) nor a tentacle bag "
                   f"({topics.JOINT_STATES}); it has {', '.join(sorted(held)) or 'no topics'}")


def reference_lead_s(reference_t: np.ndarray, reference: np.ndarray) -> float:
    """Return how long the reference held its first value: the lead before the experiment."""
    moved = np.flatnonzero(np.abs(reference - reference[0]) > 1e-9)
    return float(reference_t[moved[0]] - reference_t[0]) if moved.size else 0.0


def default_out(bag: Path) -> Path:
    """Return the folder the metrics of ``bag`` go to by default: ``<bag>_metrics`` beside it."""
    return bag.parent / f"{bag.name}_metrics"


def bench_bag_metrics(bag: Path, out: Path, *, lead_s: float | None = None,
                      overheat_c: float = 80.0, force: bool = False) -> dict:
    """Write metrics.json and plot.png of a bench bag into ``out``; return the metrics."""
    held = read_bag(bag, [topics.BENCH_STRAIN_REFERENCE, topics.EXPERIMENT_INFO])
    if topics.BENCH_STRAIN_REFERENCE not in held:
        kind = experiment_info(held, bag).get("experiment")
        raise BagError(f"{bag}: no {topics.BENCH_STRAIN_REFERENCE}, so no tracking to score"
                       + (f" (a '{kind}' identification bag: `./tentacle identify` or "
                          "`identify-thermal` takes it)" if kind else ""))
    series = bench_series(bag)
    reference_t, reference = series["reference_t"], series["reference"]
    if reference_t.size < 2:
        raise BagError(f"{bag}: {reference_t.size} reference sample(s); a run needs two or more")
    start = float(reference_t[0])
    duration = float(reference_t[-1]) - start
    lead = reference_lead_s(reference_t, reference) if lead_s is None else lead_s
    out.mkdir(parents=True, exist_ok=True)
    files = [check_output(out / name, force=force) for name in ("metrics.json", "plot.png")]
    metrics = bench_metrics(bag, duration, overheat_c, series=series, lead_s=lead,
                            start_s=start)
    metrics.update({"bag": str(bag), "lead_s": lead, "duration_s": duration,
                    "bag_timeline": timeline_check(bag, None)})
    write_text(files[0], json.dumps(metrics, indent=2) + "\n")
    plot_bench(series, files[1], f"{bag.name} (lead {lead:.0f} s)", duration)
    return metrics


def launch_reference(spec: str | None = None, *, lead_s: float | None = None,
                     hold_s: float | None = None,
                     switches: int | None = None) -> TentacleReference:
    """
    Return the tentacle reference a launch-file run played.

    What is not given is config/tentacle.yaml's reference_generator section, the parameters
    tentacle.launch.py starts the generator with.
    """
    config = yaml.safe_load(share_config(TENTACLE_CONFIG).read_text())
    shipped = config["/**/reference_generator"]["ros__parameters"]
    return parse_tentacle_reference(
        shipped["reference"] if spec is None else spec,
        lead_s=float(shipped["lead_s"] if lead_s is None else lead_s),
        hold_s=float(shipped["hold_s"] if hold_s is None else hold_s),
        switches=int(shipped.get("switches", 4) if switches is None else switches))


def tentacle_bag_metrics(bag: Path, out: Path, reference: TentacleReference, *,
                         force: bool = False) -> dict:
    """Write metrics.json and both plots of a tentacle bag into ``out``; return the metrics."""
    out.mkdir(parents=True, exist_ok=True)
    files = [check_output(out / name, force=force)
             for name in ("metrics.json", "plot.png", "tip.png")]
    series = tentacle_series(bag)
    metrics = tentacle_metrics(series, reference)
    metrics.update({"bag": str(bag), "reference": reference.spec, "finished": run_finished(bag),
                    "bag_timeline": timeline_check(bag, None)})
    write_text(files[0], json.dumps(metrics, indent=2) + "\n")
    plot_tentacle(series, reference, files[1], f"{bag.name}: {reference.spec}")
    plot_tip(series, load_tentacle_params().sections.length_m, reference.lead_s, files[2],
             f"{bag.name}: tip path")
    return metrics
