"""The demo's chapter-4 part: the cone under each tentacle controller, and its report."""

from __future__ import annotations

import math
from concurrent.futures import Executor, Future
from pathlib import Path

from tentacle_bringup import TENTACLE_CONTROLLERS
from tentacle_control.tentacle_references import AXES, TentacleReference

from .progress import run_of
from .tentacle_graph_run import run_tentacle
from .tentacle_results import LATENCY_BAR_P99_MS, LEAD_S, TentacleRun


def demo_runs(out: Path, rate_factor: float = 1.0) -> tuple[TentacleReference,
                                                            dict[str, tuple[TentacleRun, Path]]]:
    """
    Return the demo's chapter-4 runs by controller: (run, its folder).

    The demo's chapter-4 runs: the cone of the bar (20°, 1/60 Hz, one period after the
    ``LEAD_S`` lead) under each of ``TENTACLE_CONTROLLERS``, by controller: (run, its folder).
    """
    from tentacle_control.tentacle_references import parse_tentacle_reference

    reference = parse_tentacle_reference("conical:20:60", lead_s=LEAD_S, hold_s=60.0)
    return reference, {controller: (TentacleRun(f"tentacle-cone-{controller}", reference,
                                                controller, rate_factor),
                                    out / "tentacle" / f"tentacle-cone-{controller}")
                       for controller in TENTACLE_CONTROLLERS}


def submit_tentacle_demo(pool: Executor, out: Path) -> dict[str, Future]:
    """Submit the demo's tentacle runs in process (``tentacle_inprocess``) into ``pool``."""
    from .tentacle_inprocess import record_tentacle_in_process

    return {controller: pool.submit(record_tentacle_in_process, *job)
            for controller, job in demo_runs(out)[1].items()}


def finish_tentacle_demo(jobs: dict[str, Future]) -> dict[str, dict]:
    """``submit_tentacle_demo``'s runs, waited for: their metrics by controller."""
    return {controller: job.result() for controller, job in jobs.items()}


def run_tentacle_demo(out: Path, rate_factor: float = 1.0, *,
                      runs: dict[str, dict] | None = None) -> dict:
    """
    Run the demo's chapter-4 part (``demo_runs``) and append its section to the report.

    The demo's chapter-4 part (``demo_runs``); appends its section to ``out/report.md`` and
    returns the results for summary.json. ``runs``: the in-process runs' metrics
    (``submit_tentacle_demo``), else both run through the graph here.

    Through the graph it runs in real time, as on the hardware: the loop latency is wall time,
    and faster than real time the 2 cores carry that many times the messages, which shows in the
    latency (benchmarks/loop_latency.py measures both). In process: the same bag, metrics and
    plots, but no latency.
    """
    reference, planned = demo_runs(out, rate_factor)
    results = runs
    if results is None:
        results = {}
        for k, (controller, job) in enumerate(planned.items(), 1):
            with run_of(k, len(planned)):
                results[controller] = run_tentacle(*job)
    return tentacle_section(out, reference, results, None if runs is not None else rate_factor)


def _ms(value: float) -> str:
    return f"{value:.2f}" if math.isfinite(value) else "–"


def tentacle_section(out: Path, reference: TentacleReference, results: dict,
                     rate_factor: float | None) -> dict:
    """Write the tentacle's section of ``out/report.md``; return its summary entry."""
    pid, recommended = results["pid"], results["recommended"]
    ratio = recommended["mean_rmse_deg_x1y1x2y2"] / pid["mean_rmse_deg_x1y1x2y2"]
    how = ("in process (plant, virtual firmware and the six axis loops of axis_controller, no "
           "DDS; "
           "`--full` runs it through the graph in real time)" if rate_factor is None else
           "on the virtual tentacle: mock_driver, the six axis controllers in one process, "
           "reference generator and recorder "
           f"over DDS, {rate_factor:g}x real time")
    lines = ["", "## The tentacle (thesis chapter 4)", "",
             f"`conical:20:60` (eq. 4.5, one period after a {LEAD_S:g} s lead, scored after the "
             f"lead) {how}.", ""]
    if rate_factor is not None:
        worst_p99 = max(m["latency_ms"]["p99"] for m in results.values())
        lines.append("- loop latency p99 (joint_states publish -> the first command answering "
                     "it, back at the "
                     f"driver): worst {worst_p99:.2f} ms (bar <= {LATENCY_BAR_P99_MS:g} ms: "
                     f"{'met' if worst_p99 <= LATENCY_BAR_P99_MS else 'missed'}"
                     f"{'' if rate_factor == 1.0 else '; measured faster than real time'})")
    lines += [
        "- recommended / pid mean RMSE over x1 y1 x2 y2: "
        f"{recommended['mean_rmse_deg_x1y1x2y2']:.3f}° / "
        f"{pid['mean_rmse_deg_x1y1x2y2']:.3f}° = **{ratio:.2f}x** (bar <= 0.7x: "
        f"{'met' if ratio <= 0.7 else 'missed'})",
        "", "| controller | " + " | ".join(f"RMSE {a} (°)" for a in AXES) +
        " | loop latency p50 / p99 (ms) | overheat events | MOSFET-limit events |",
        "|---|" + "---|" * (len(AXES) + 3)]
    for controller, m in results.items():
        lines.append(f"| {controller} | "
                     + " | ".join(f"{m['axes'][a]['rmse_deg']:.2f}" for a in AXES)
                     + f" | {_ms(m['latency_ms']['p50'])} / {_ms(m['latency_ms']['p99'])} | "
                       f"{m['overheat_events']} | "
                       f"{m['mosfet_limit_events']} |")
    lines.append("")
    for controller in TENTACLE_CONTROLLERS:
        name = f"tentacle-cone-{controller}"
        lines += [f"![{name}](tentacle/{name}/{name}.png)",
                  f"![{name} tip](tentacle/{name}/{name}_tip.png)", ""]
    with (out / "report.md").open("a") as report:
        report.write("\n".join(lines) + "\n")
    return {"reference": reference.spec, "rate_factor": rate_factor,
            "ratio_recommended_to_pid": ratio,
            "runs": results}
